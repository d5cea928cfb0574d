"""`python -m experiments.report2 DIR...`: report 2's claims from every study that tests them,
decided together, into docs/results.md and docs/data/report2_claims.json.

Each DIR is the --out of one study: `experiments.unity_studies` (claims.json),
`experiments.co_optimization` (results.json with "verdicts") or `experiments.fall_detection`
(results.json with "claims"). Their claims are decided again as ONE family (Holm over every
claim of report 2 given), so a verdict here can differ from the one on a study's own page,
which corrects only over that study's claims. The data file keeps each claim's test inputs
(per-seed values) and each study's date, commit, command and device;
`tests/test_claims_registry.py` recomputes every verdict in it. A study given again replaces
its claims there; the claims of studies not given are kept and decided again with the new
ones (so the study directories, which runs/ does not keep, are needed only once). The generated block sits
between the markers below in results.md and replaces the block there; the rest of the file
is left as it is.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex

from experiments import claims
from experiments.common import write_block
from experiments.co_optimization import SPECS
from ppo_mjx import cli, provenance

BEGIN, END = "<!-- report2 -->", "<!-- /report2 -->"
DATA = os.path.join("data", "report2_claims.json")
UNDECIDED = ("verdict", "p_holm")


def study_claims(out: str) -> tuple[str, list[dict], dict | None]:
    """(The study's name, its claims undecided, its provenance) from one study's --out."""

    def undecided(records, study):
        return [{**{k: v for k, v in r.items() if k not in UNDECIDED}, "study": study} for r in records]

    unity = os.path.join(out, "claims.json")
    if os.path.exists(unity):
        saved = json.load(open(unity))
        study = f"unity {saved['study']}"
        return study, undecided(saved["claims"], study), saved.get("provenance")
    path = os.path.join(out, "results.json")
    if not os.path.exists(path):
        raise ValueError(f"{out!r} holds no study results (claims.json or results.json)")
    saved = json.load(open(path))
    if "verdicts" in saved:  # co-optimization: one claim per experiment and metric, then the training curves
        study = f"co-optimization {saved['env']}" + preset_suffix(saved.get("provenance"))
        labels = {m: label for m, label, _ in SPECS[saved["env"]]["metrics"]}
        records = [
            {**rec, "claim": f"{v['name']}: {v['claim']} ({labels[m]})", "unit": rec.get("unit") or labels[m]}
            for v in saved["verdicts"]
            for m, rec in v["metrics"].items()
        ] + saved.get("training_claims", [])
        return study, undecided(records, study), saved.get("provenance")
    if "claims" in saved:  # fall detection
        return "fall detection biped", undecided(saved["claims"], "fall detection biped"), saved.get("provenance")
    raise ValueError(f"{path!r} is neither a co-optimization nor a fall-detection result")


def preset_suffix(made: dict | None) -> str:
    """' (PRESET)' when the study's command named --preset, so that two studies of one env with
    different hyperparameters are two studies, not one replacing the other."""
    argv = shlex.split((made or {}).get("command", ""))
    for i, a in enumerate(argv):
        if a == "--preset" and i + 1 < len(argv):
            return f" ({argv[i + 1]})"
        if a.startswith("--preset="):
            return f" ({a.split('=', 1)[1]})"
    return ""


def collect(dirs: list[str]) -> tuple[list[dict], dict[str, dict]]:
    """(Every claim of the studies in `dirs`, decided together; {study: {dir, provenance}})."""
    records, sources = [], {}
    for d in dirs:
        study, found, made = study_claims(d)
        if study in sources:
            raise ValueError(f"two directories hold {study}: {sources[study]['dir']!r} and {d!r}")
        missing = [r["claim"] for r in found if "inputs" not in r]
        if missing:
            raise ValueError(f"{d!r}: claims without their test inputs (written before they were kept): {missing}")
        sources[study] = {"dir": d, "provenance": made}
        records += found
    # from the inputs, not the stored numbers: the studies' JSON writes an undefined p or CI as null
    return claims.recompute(records), sources


def markdown(decided: list[dict], sources: dict[str, dict], command: str) -> str:
    lines = [
        BEGIN,
        f"### Report 2's claims, decided together (generated: `{command}`)",
        "",
        f"Holm's correction over all {len(decided)} claims below; each study's own page corrects over its "
        f"claims only. Per-seed data of every test: [{DATA}]({DATA}); `tests/test_claims_registry.py` "
        "recomputes each verdict from it with scipy, independently of `experiments.claims`. Made:",
    ]
    for study, s in sources.items():
        made = s["provenance"]
        lines.append(f"- {study}: " + (provenance.line(made) if made else "provenance not recorded"))
    return "\n".join(lines + [""] + claims.table(decided) + [END])


def write(dirs: list[str], results: str = "docs/results.md", update: bool = False) -> list[dict]:
    """Decide the claims of `dirs` together with those of the studies already in the data file
    and not given again, write the data file and the results block. A study given again
    replaces its claims only with `update` (--update-docs); else it is refused, naming it."""
    decided, sources = collect(dirs)  # every check before anything is written
    docs = os.path.dirname(os.path.abspath(results))
    path = os.path.join(docs, DATA)
    if os.path.exists(path):  # the studies in the file keep their place; one given again is replaced there
        kept = json.load(open(path))
        replaced = [study for study in sources if study in kept["sources"]]
        if replaced and not update:
            raise ValueError(
                f"{path} already holds the claims of {replaced} (from "
                f"{[kept['sources'][s]['dir'] for s in replaced]}); pass --update-docs to replace them"
            )
        records = [c for c in kept["claims"] if c["study"] not in sources] + decided
        sources = {**kept["sources"], **sources}  # a key in both keeps the file's position
        order = list(sources)
        records = sorted(records, key=lambda c: order.index(c["study"]))  # stable: a study's claims keep their order
        decided = claims.decide([{k: v for k, v in c.items() if k not in UNDECIDED} for c in records])
    claims.save(path, decided, sources)
    write_block(results, BEGIN, END, markdown(decided, sources, "python -m experiments.report2 " + " ".join(dirs)))
    return decided


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.report2", description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", help="study output directories")
    parser.add_argument("--out", default="docs/results.md")
    parser.add_argument(
        "--update-docs", action="store_true", help="replace the claims of a study already in the data file"
    )
    args = cli.parse_args(parser, argv)
    decided = write(args.dirs, args.out, args.update_docs)
    print(
        f"[report2] {len(decided)} claims decided together into {args.out} and "
        f"{os.path.join(os.path.dirname(args.out) or '.', DATA)}"
    )


if __name__ == "__main__":
    cli.command(main)

"""`python -m experiments.report DIR...`: collect sweep summaries into docs/results.md.

For each study directory (written by experiments.sweep / experiments.studies) it shows
the learning-curve plot, report 1's takeaway, the verdict of each of its claims tested as
stated (`experiments.claims`: effect, 95% CI, p, and Holm's adjustment over all claims
given to one report command), and, beside them, a description of what the data show. Plots are copied next to the markdown so the document is portable.
A study given again replaces its section; the sections of studies not given are kept, so
`report runs/studies/lift` adds lift's studies next to reach's.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil

import numpy as np

from experiments import claims, claims_registry
from experiments.common import replace_block
from experiments.studies import CLAIMS, ORDER, REPORT_TAKEAWAYS

BEGIN, END = "<!-- studies -->", "<!-- /studies -->"
DATA = os.path.join("data", "report1_claims.json")  # under docs/: every decided claim with its per-seed inputs
FAMILY = "report 1"  # the registry's Holm family of these claims
TASKS = {"franka_reach": "reach", "franka_lift": "lift"}
TABLE_HEADING = "Report 1's claims, decided together"


def study_claims(study: str, summary: dict) -> list[dict]:
    """Report 1's claims about `study` (studies.CLAIMS), each tested on the per-seed data of its
    summary.json (`claims.trend` / `claims.arms`); undecided until `claims.decide`."""
    points = summary["points"]
    field = next(iter(summary["grid"]))
    per_seed = lambda key, p: np.array([np.nan if v is None else v for v in points[p][key]], float)
    out = []
    for kind, how, level, text in CLAIMS.get(study, []):
        if kind == "factor":  # one factor's level against the other, averaged over the rest, by seed
            mine = [p for p, pt in enumerate(points) if pt["values"][how] == level]
            other = [p for p, pt in enumerate(points) if pt["values"][how] != level]
            mean = lambda ps: np.mean([per_seed("final_return_per_seed", p) for p in ps], 0)
            result = claims.tested("arms", a=mean(mine), b=mean(other), better="higher")
        else:
            order = np.argsort([_number(pt["values"][field]) for pt in points])
            x = [_number(points[p]["values"][field]) for p in order]
            if kind == "faster":  # env steps to the threshold; a seed that never reached it counts the whole run
                budget = summary.get("env_steps_total") or np.nan
                y = np.array([np.nan_to_num(per_seed("steps_to_threshold_per_seed", p), nan=budget) for p in order])
                result = claims.tested("trend", x=x, y=-y, direction=how)  # fewer steps is better
                result["unit"] = "env steps fewer per grid step"
            elif kind == "trend":
                result = claims.tested(
                    "trend", x=x, y=np.array([per_seed("final_return_per_seed", p) for p in order]), direction=how
                )
                result["unit"] = "final return per grid step"
            else:  # "ends": the claimed end against the other end
                lo, hi = order[0], order[-1]
                good, bad = (lo, hi) if how == "lower" else (hi, lo)
                result = claims.tested(
                    "arms",
                    a=per_seed("final_return_per_seed", good),
                    b=per_seed("final_return_per_seed", bad),
                    better="higher",
                )
                result["unit"] = "final return"
        out.append({**result, "claim": text, "study": registry_study(study, summary)})
    return out


def registry_study(study: str, summary: dict) -> str:
    """The registry's name of a report-1 study ("report 1: reach gamma")."""
    return f"report 1: {TASKS.get(summary['env'], summary['env'])} {study}"


def _owns(key: str, study: str) -> bool:
    """Whether the section headed `key` ("### gamma on franka_reach") is registry study `study`."""
    name, _, env = key[4:].partition(" on ")
    return study == registry_study(name, {"env": env})


def _number(v) -> float:
    from experiments.sweep import as_number

    return as_number(v)


def _study(study_dir: str) -> str | None:
    return next((s for s in REPORT_TAKEAWAYS if os.path.basename(os.path.normpath(study_dir)) == s), None)


def section(study_dir: str, docs: str, verdicts: list[dict]) -> str:
    """The markdown of one study: plot, our data's takeaway, report 1's claim, and the
    verdict of each of its claims (decided over all claims of the report)."""
    summary = json.load(open(os.path.join(study_dir, "summary.json")))
    study = _study(study_dir)
    tag = (
        os.path.basename(os.path.dirname(os.path.normpath(study_dir)))
        + "_"
        + os.path.basename(os.path.normpath(study_dir))
    )
    plot = os.path.join(docs, "figures", f"{tag}.png")
    os.makedirs(os.path.dirname(plot), exist_ok=True)
    curve = os.path.join(study_dir, "learning_curve.png")
    if os.path.exists(curve) or not os.path.exists(plot):  # a study filed from its data alone keeps its figure
        shutil.copy(curve, plot)
    theirs = REPORT_TAKEAWAYS[study][1] if study else "–"
    lines = [
        f"### {summary['name']} ({len(summary['seeds'])} seeds)",
        "",
        f"![{tag}](figures/{tag}.png)",
        "",
        f"- **Report 1:** {theirs}",
    ]
    lines += [f'- **Claim "{v["claim"]}":** {claims.describe(v)}' for v in verdicts] or ["- **Claim:** n/a"]
    lines += [f"- **What the data show (descriptive):** {summary['takeaway']}", ""]
    md = open(os.path.join(study_dir, "summary.md")).read().split("\n")
    table = [l for l in md if l.startswith("|")]
    execution = [l for l in md if l.startswith(("Trained inside", "Execution"))]
    return "\n".join(lines + table + [""] + execution).rstrip("\n") + "\n"  # as _sections reads it back


def _key(section_text: str) -> str:
    """A study section's identity: its heading without the seed count ("### gamma on
    franka_reach (5 seeds)" is "### gamma on franka_reach"), so that a rerun with other seeds
    or an older section without a plot is replaced, not kept beside it."""
    return re.sub(r" \(\d+ seeds?\)$", "", section_text.split("\n", 1)[0])


def _sections(block: str) -> dict[str, str]:
    """The study sections ("### ..." up to the next one) of a generated block, by _key."""
    parts = [part for part in block.split("\n### ")[1:] if not part.startswith(TABLE_HEADING)]  # remade each time
    return {_key("### " + part): "### " + part.rstrip("\n") + "\n" for part in parts}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.report", description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", help="study directories (each with summary.json) or parents of them")
    p.add_argument("--out", default="docs/results.md")
    args = p.parse_args(argv)
    docs = os.path.dirname(os.path.abspath(args.out))
    study_dirs = []
    for d in args.dirs:
        if os.path.exists(os.path.join(d, "summary.json")):
            study_dirs.append(d)
        else:
            # "all" is experiments.studies' merged program; its studies are reported one by one
            found = (
                [s for s in os.listdir(d) if s != "all" and os.path.exists(os.path.join(d, s, "summary.json"))]
                if os.path.isdir(d)
                else []
            )
            if not found:  # checked before anything is written, so docs/results.md stays as it was
                p.error(f"{d!r} is neither a study directory (with summary.json) nor a parent of study directories")
            study_dirs += [
                os.path.join(d, s)
                for s in sorted(found, key=lambda s: (ORDER.index(s) if s in ORDER else len(ORDER), s))
            ]
    text = open(args.out).read() if os.path.exists(args.out) else "# Results\n\n"
    # a study reported before and not given now keeps its section; one given again is replaced in place
    sections = _sections(text[text.index(BEGIN) : text.index(END)]) if BEGIN in text else {}
    summaries = {d: json.load(open(os.path.join(d, "summary.json"))) for d in study_dirs}
    names = {d: registry_study(_study(d), summaries[d]) for d in study_dirs if _study(d)}  # report 1's studies
    tested = [study_claims(_study(d), summaries[d]) if d in names else [] for d in study_dirs]
    # Holm over the registry's family: these claims, those of studies reported before (kept in the
    # data file) and the family's claims not run yet (p = 1)
    path = os.path.join(docs, DATA)
    new_studies = {c["study"] for group in tested for c in group}
    kept = json.load(open(path)) if os.path.exists(path) else {"claims": [], "sources": {}}
    records = [c for c in kept["claims"] if c["study"] not in new_studies] + [c for group in tested for c in group]
    order = list(dict.fromkeys([c["study"] for c in kept["claims"]] + [c["study"] for c in records]))
    records.sort(key=lambda c: order.index(c["study"]))  # a study given again keeps its place (stable sort)
    size = claims_registry.family_size(FAMILY)
    decided = claims.decide([{k: v for k, v in c.items() if k not in ("verdict", "p_holm")} for c in records], size)
    sources = {**kept["sources"], **{names[d]: {"dir": d, "provenance": summaries[d].get("provenance")} for d in names}}
    claims.save(path, decided, sources, size)
    for d in study_dirs:
        new = section(d, docs, [c for c in decided if c["study"] == names.get(d)])
        sections[_key(new)] = new
    for c in decided:  # a kept section's claim lines, decided again with the new claims
        line = re.compile(rf'^- \*\*Claim "{re.escape(c["claim"])}":\*\* .*$', flags=re.M)
        for key in [k for k in sections if _owns(k, c["study"])]:
            sections[key] = line.sub(lambda m, c=c: f'- **Claim "{c["claim"]}":** {claims.describe(c)}', sections[key])
    table = [
        f"### {TABLE_HEADING} (Holm over the registry's {size} claims of report 1; those not run count with p = 1)",
        "",
        f"Per-seed data of every test: [{DATA}]({DATA}); `tests/test_claims_registry.py` recomputes each verdict "
        "from it with scipy, independently of `experiments.claims`.",
        "",
        *claims.table(decided),
        "",
    ]
    body = "\n".join([BEGIN, "## Hyperparameter studies (report 1)", ""] + table + list(sections.values()) + [END])
    text = replace_block(text, BEGIN, END, body)
    os.makedirs(docs, exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)
    print(f"[report] wrote {args.out}: {len(study_dirs)} studies given, {len(sections)} in all")


if __name__ == "__main__":
    main()

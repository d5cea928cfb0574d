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

from experiments import claims
from experiments.studies import CLAIMS, ORDER, REPORT_TAKEAWAYS

BEGIN, END = "<!-- studies -->", "<!-- /studies -->"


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
                    "arms", a=per_seed("final_return_per_seed", good), b=per_seed("final_return_per_seed", bad)
                )
                result["unit"] = "final return"
        out.append({**result, "claim": text, "study": study})
    return out


def _number(v) -> float:
    from experiments.sweep import _as_number

    return _as_number(v)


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
    shutil.copy(os.path.join(study_dir, "learning_curve.png"), plot)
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
    parts = block.split("\n### ")[1:]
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
    tested = [
        study_claims(_study(d), json.load(open(os.path.join(d, "summary.json")))) if _study(d) else []
        for d in study_dirs
    ]
    decided = iter(claims.decide([c for group in tested for c in group]))  # Holm over the report's claims
    for d, group in zip(study_dirs, tested):
        new = section(d, docs, [next(decided) for _ in group])
        sections[_key(new)] = new
    body = "\n".join([BEGIN, "## Hyperparameter studies (report 1)", ""] + list(sections.values()) + [END])
    text = (
        text[: text.index(BEGIN)] + body + text[text.index(END) + len(END) :]
        if BEGIN in text
        else text + "\n" + body + "\n"
    )
    os.makedirs(docs, exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)
    print(f"[report] wrote {args.out}: {len(study_dirs)} studies given, {len(sections)} in all")


if __name__ == "__main__":
    main()

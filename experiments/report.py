"""`python -m experiments.report DIR...`: collect sweep summaries into docs/results.md.

For each study directory (written by experiments.sweep / experiments.studies) it shows
the learning-curve plot, our takeaway computed from the data, report 1's takeaway, and
whether they agree. Plots are copied next to the markdown so the document is portable.
A study given again replaces its section; the sections of studies not given are kept, so
`report runs/studies/lift` adds lift's studies next to reach's.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil

from experiments.studies import ORDER, REPORT_TAKEAWAYS

BEGIN, END = "<!-- studies -->", "<!-- /studies -->"


def agreement(study: str, summary: dict) -> str:
    if study not in REPORT_TAKEAWAYS:
        return "n/a"
    direction, _, best_values = REPORT_TAKEAWAYS[study]
    if best_values is not None:
        best = summary["points"][summary["best_point"]]["values"]
        return "agrees" if all(best.get(k) == v for k, v in best_values.items()) else "disagrees"
    return "agrees" if summary.get("direction") == direction else "disagrees"


def _significance(summary: dict) -> str:
    """A caveat when the Welch test behind our takeaway (sweep.evidence) is not significant."""
    test = summary.get("test") or {}
    if not test.get("kind") or test["p"] < 0.05:
        return ""
    if math.isnan(test["p"]):
        return " (our takeaway is untested: the test needs 2 finite seeds per point, with spread)"
    what = {"ends": "the grid's two ends differ", "middle": "our best beats both ends"}.get(
        test["kind"], "our best beats the runner-up")
    return f" (but not significantly: that {what} has Welch p = {test['p']:.2g})"


def section(study_dir: str, docs: str) -> str:
    summary = json.load(open(os.path.join(study_dir, "summary.json")))
    study = next((s for s in REPORT_TAKEAWAYS if os.path.basename(os.path.normpath(study_dir)) == s), None)
    tag = os.path.basename(os.path.dirname(os.path.normpath(study_dir))) + "_" + os.path.basename(os.path.normpath(study_dir))
    plot = os.path.join(docs, "figures", f"{tag}.png")
    os.makedirs(os.path.dirname(plot), exist_ok=True)
    shutil.copy(os.path.join(study_dir, "learning_curve.png"), plot)
    theirs = REPORT_TAKEAWAYS[study][1] if study else "–"
    lines = [f"### {summary['name']} ({len(summary['seeds'])} seeds)", "", f"![{tag}](figures/{tag}.png)", "",
             f"- **Ours:** {summary['takeaway']}", f"- **Report 1:** {theirs}",
             f"- **Agreement:** {agreement(study, summary) if study else 'n/a'}{_significance(summary)}", ""]
    md = open(os.path.join(study_dir, "summary.md")).read().split("\n")
    table = [l for l in md if l.startswith("|")]
    execution = [l for l in md if l.startswith(("Trained inside", "Execution"))]
    return "\n".join(lines + table + [""] + execution).rstrip("\n") + "\n"  # as _sections reads it back


def _key(section_text: str) -> str:
    """A study section's identity: the tag of its plot (task_study, e.g. "reach_gamma"),
    else its heading line."""
    plot = re.search(r"^!\[([^\]]+)\]", section_text, re.M)
    return plot.group(1) if plot else section_text.split("\n", 1)[0]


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
            found = [s for s in os.listdir(d) if s != "all" and os.path.exists(os.path.join(d, s, "summary.json"))] \
                if os.path.isdir(d) else []
            if not found:  # checked before anything is written, so docs/results.md stays as it was
                p.error(f"{d!r} is neither a study directory (with summary.json) nor a parent of study directories")
            study_dirs += [os.path.join(d, s) for s in sorted(found, key=lambda s: (ORDER.index(s) if s in ORDER else len(ORDER), s))]
    text = open(args.out).read() if os.path.exists(args.out) else "# Results\n\n"
    # a study reported before and not given now keeps its section; one given again is replaced in place
    sections = _sections(text[text.index(BEGIN): text.index(END)]) if BEGIN in text else {}
    for d in study_dirs:
        new = section(d, docs)
        sections[_key(new)] = new
    body = "\n".join([BEGIN, "## Hyperparameter studies (report 1)", ""] + list(sections.values()) + [END])
    text = text[: text.index(BEGIN)] + body + text[text.index(END) + len(END):] if BEGIN in text else text + "\n" + body + "\n"
    os.makedirs(docs, exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)
    print(f"[report] wrote {args.out}: {len(study_dirs)} studies given, {len(sections)} in all")


if __name__ == "__main__":
    main()

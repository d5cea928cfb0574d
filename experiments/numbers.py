"""`python -m experiments.numbers [--check]`: the README's numbers table, generated from the
data that docs/ holds, so that no number in it is typed by hand.

Sources: the bench's goals (experiments.bench.report.goals over docs/benchmarks.json), the
acceptance runs filed by the GPU plan (docs/data/campaign/STEP/acceptance.json, with the plan's
currency test) or, for a task none of them ran, its last acceptance page (docs/acceptance/),
and the claims decided in docs/data/report{1,2}_claims.json. It rewrites the block between
BEGIN and END in README.md; --check only compares, and exits 1 naming the first difference.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys

from experiments import campaign, claims_registry
from experiments.bench.report import goals, startup_ratios
from experiments.common import replace_block
from ppo_mjx import provenance

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BEGIN, END = "<!-- numbers -->", "<!-- /numbers -->"
SHORT = {"franka_reach": "reach", "franka_lift": "lift", "pendulum": "pendulum", "biped": "biped"}
RESULTS = "docs/results.md#acceptance-python--m-experimentsacceptance-reachliftbipedpendulum"

# Each task's acceptance target, the plan steps that run it (label each), and its last page
# from before the plan, with why that page's run is not current (None: it is).
ACCEPTANCE = (
    ("biped", "biped walks 10 m in a 20 s episode within 15 min", {}, "acceptance/biped_h100.md", None),
    (
        "reach",
        "reach ≥ 95% within 5 min",
        {
            "reach_acceptance_s0": "seed 0",
            "reach_band_acceptance_s0": "the yaw-band grid's best point, seed 0",
            "reach_acceptance_s1": "seed 1",
            "reach_acceptance_s2": "seed 2",
        },
        "acceptance/reach_h100.md",
        "old learner",
    ),
    (
        "lift",
        "lift ≥ 80% within 20 min",
        {"lift_acceptance_s0": "seed 0", "lift_acceptance_s1": "seed 1"},
        "acceptance/lift_h100_speed_limit_shared.md",
        "old code: before the learner and lift-physics fixes of 2026-12-18",
    ),
)


def _gpu(device: str) -> str:
    """ "NVIDIA H100 80GB HBM3" -> "H100", "1 x cpu (cpu)" -> "CPU"; any other name as it is."""
    found = re.search(r"\b[A-Z]\d{2,3}\b", device)
    return found.group(0) if found else "CPU" if "cpu" in device.lower() else device


def _when(res: dict, section: str) -> str:
    info = res.get("measured", {}).get(section, res["info"])
    return f"{_gpu(info['device'])}, {info['date']}"


def _values(g: dict, unit: str = "") -> str:
    return ", ".join(f"{SHORT.get(k, k)} {v:.3g}{unit}".strip() for k, v in g["values"].items())


def _verdict(g: dict, limit: float) -> str:
    if g["met"] == "yes":
        return "met"
    below = [SHORT[k] for k, v in g["values"].items() if v < limit]
    return f"**not met** ({', '.join(below)})" if len(below) < len(g["values"]) else "**not met**"


def bench_rows(res: dict) -> list[tuple[str, str, str]]:
    """(claim, value, link) rows of the bench's goals."""
    g = {row["key"]: row for row in goals(res)}
    link = "[benchmarks](docs/benchmarks.md#goals)"
    rows = []
    if g["sweep"]["values"]:
        rows.append(
            (
                f"vmapped 8 × 4 sweep against 32 sequential runs ({_when(res, 'sweep')}; goal 8×)",
                f"{_values(g['sweep'], '×')} faster: {_verdict(g['sweep'], 8)}".strip(),
                link,
            )
        )
    fused = f"{_values(g['fused'])}: {_verdict(g['fused'], 0.8)}" if g["fused"]["values"] else "not measured"
    pool = f"{_values(g['resets'])}: {_verdict(g['resets'], 0.9)}" if g["resets"]["values"] else "not measured"
    rows.append(
        (
            f"fused training against the env's raw physics, 4,096 envs, reset pool on ({_when(res, 'fused')}; "
            "goal 0.8; with the pool, side by side against per-step resets: goal 0.9)",
            f"{fused}; side by side: {pool}",
            link,
        )
    )
    for key, claim, limit in (
        ("brax", "ours / Brax's PPO, env steps/s after compile", 1.5),
        ("race", "Brax / ours, time to a return, compile included, Brax without its evaluation passes", 1.0),
    ):
        value = f"{_values(g[key], '×')}: {_verdict(g[key], limit)}" if g[key]["values"] else "not measured"
        rows.append((f"{claim} ({_when(res, 'race')}; goal {limit:g}×)", value, link))
    rows.append(fair_race_row(res, link))
    compile_ = [g[k] for k in ("compile", "compile_warm")]
    rows.append(
        (
            "cold compile ≤ 30 s and warm start ≤ 5 s on every task's preset (GPU)",
            "; ".join(f"{_values(c)}: {_verdict(c, 1)}" for c in compile_ if c["values"]) or "not measured",
            link,
        )
    )
    return rows


def fair_race_row(res: dict, link: str) -> tuple[str, str, str]:
    """The race as a user feels it on a rerun: both sides on one warm JAX cache, Brax / ours
    time to the threshold with startup included and excluded (races run with the cold/warm pair)."""
    raced = [r for r in res.get("race", []) if "warm" in r]
    claim = "Brax / ours, time to a return on a rerun: one warm JAX cache shared by both sides"
    if not raced:
        return f"{claim} (GPU; goal 1×)", "not measured (the GPU plan's `bench_race`)", link
    parts = []
    for r in raced:
        shown = [f"{v:.3g}×" if v is not None else "– (a side never reached it)" for v in startup_ratios(r["warm"])]
        parts.append(f"{SHORT.get(r['env'], r['env'])} {shown[0]} (startup excluded: {shown[1]})")
    info = raced[-1].get("measured", res.get("measured", {}).get("race", res["info"]))
    return f"{claim} ({_gpu(info['device'])}, {info['date']}; goal 1×)", "; ".join(parts), link


def _acceptance_json(docs: str, step: str) -> dict | None:
    path = os.path.join(docs, "data", "campaign", step, "acceptance.json")
    return json.load(open(path)) if os.path.exists(path) else None


def _run_words(r: dict) -> str:
    """A filed acceptance run's verdict: met at T min, or not met with its final value."""
    if r["passed"]:
        return f"met at {r['first_met']['wall_s'] / 60:.1f} min"
    final = r["final"]
    return f"**not met**: {final[r['metric']]:.3g} at {final['wall_s'] / 60:.1f} min"


def _page_words(page: str) -> tuple[str, str]:
    """(verdict words, "GPU, date") of an acceptance page written by experiments.acceptance:
    its first bold verdict and, when not met, its last checkpoint row."""
    text = open(page).read()
    verdict = re.search(r"^\*\*(met|not met)\*\*: (.*)$", text, re.M)
    device = re.search(r"Device: (.*?) \(", text).group(1)
    date = re.search(r"; (\d{4}-\d\d-\d\d);", text).group(1)
    if verdict.group(1) == "met":
        words = "met at " + re.search(r"first at ([\d.]+ min)", verdict.group(2)).group(1)
    else:
        table = [line for line in text.splitlines() if line.startswith("| ") and line[2].isdigit()]
        header = next(line for line in text.splitlines() if line.startswith("| update |")).split(" | ")
        last = table[-1].split(" | ")
        metric = header[3]
        words = f"**not met**: {metric} {last[3]} at {float(last[2]):.1f} min"
    return words, f"{_gpu(device)}, {date}"


def acceptance_rows(docs: str) -> list[tuple[str, str, str]]:
    plan = campaign.load_plan("default")
    current = campaign.current_steps(docs, provenance.code_fingerprint(), plan)
    rows = []
    for _task, target, steps, page, stale in ACCEPTANCE:
        runs = [(label, step, _acceptance_json(docs, step)) for step, label in steps.items()]
        runs = [(label, step, r) for label, step, r in runs if r is not None]
        if runs:
            where = ", ".join(sorted({f"{_gpu(r['device'])}, {r['date']}" for *_, r in runs}))
            words = "; ".join(
                f"{label}: {_run_words(r)}" + ("" if step in current else " (not current)") for label, step, r in runs
            )
            rows.append((f"{target} ({where})", words, f"[results]({RESULTS})"))
            continue
        words, where = _page_words(os.path.join(docs, page))
        if stale:
            words = f"**not measured** with the current code (the last run, {where}, {stale}: {words})"
        rows.append((f"{target} ({where})" if not stale else target, words, f"[results]({RESULTS})"))
    return rows


def claims_rows(docs: str) -> list[tuple[str, str, str]]:
    rows = []
    for report, data, anchor in (
        ("report 1", "report1_claims.json", "#hyperparameter-studies-report-1"),
        ("report 2", "report2_claims.json", "#report-2-co-optimization-fall-detection-and-hyperparameters"),
    ):
        path = os.path.join(docs, "data", data)
        if not os.path.exists(path):
            continue
        data = json.load(open(path))
        verdicts = [c["verdict"] for c in data["claims"]]
        registered = claims_registry.family_size(report)
        where = ", ".join(
            sorted(
                {f"{_gpu(s['provenance']['device'])}, {s['provenance']['date'][:10]}" for s in data["sources"].values()}
            )
        )
        rows.append(
            (
                f"{report}'s claims with data, decided together ({len(verdicts)} of the {registered} registered; "
                f"{where})",
                f"{verdicts.count('agrees')} agree, {verdicts.count('disagrees')} refuted, "
                f"{verdicts.count('inconclusive')} inconclusive",
                f"[results](docs/results.md{anchor})",
            )
        )
    return rows


def table(docs: str = os.path.join(ROOT, "docs")) -> str:
    """The README's block: BEGIN, the table of every row, END."""
    res = json.load(open(os.path.join(docs, "benchmarks.json")))
    rows = bench_rows(res) + acceptance_rows(docs) + claims_rows(docs)
    lines = [BEGIN, "| claim | value | where |", "|---|---|---|"]
    lines += [f"| {claim} | {value} | {link} |" for claim, value, link in rows]
    return "\n".join(lines + [END])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.numbers", description=__doc__.split("\n\n")[0])
    parser.add_argument("--readme", default=os.path.join(ROOT, "README.md"))
    parser.add_argument("--docs", default=os.path.join(ROOT, "docs"))
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 if the README differs")
    args = parser.parse_args(argv)
    text = open(args.readme).read()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{args.readme}: no {BEGIN} ... {END} block to write the numbers into")
    block = table(args.docs)
    new = replace_block(text, BEGIN, END, block)
    if args.check:
        if new != text:
            old = text[text.index(BEGIN) : text.index(END) + len(END)].splitlines()
            first = next((a, b) for a, b in zip(old + [""] * 99, block.splitlines() + [""] * 99) if a != b)
            print(f"README's numbers differ from the data: printed {first[0]!r}, the data give {first[1]!r}")
            sys.exit(1)
        return
    with open(args.readme, "w") as f:
        f.write(new)


if __name__ == "__main__":
    main()

"""The co-optimization study's outputs: table.md, generalization.png, training_curves.png
and results.json."""

from __future__ import annotations

import json
import os
from typing import Sequence

import numpy as np

from experiments import claims as claims_lib
from experiments.co_optimization.spec import SETTINGS, SPECS
from experiments.common import fmt, jsonable
from experiments.stats import ci95
from ppo_mjx import logs, runner


def write_report(summary: dict, curves: dict, results: dict[str, runner.Result], out: str) -> None:
    """generalization.png, training_curves.png, results.json and table.md into `out`."""
    env_name = summary["env"]
    spec = SPECS[env_name]
    settings, values, seeds = list(summary["settings"]), summary["values"], summary["seeds"]
    param, unit = summary["param"], summary["unit"]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    conv = {key: summary["settings"][key]["convergence"] for key in settings}
    labels = {key: f"{SETTINGS[key][0]} {SETTINGS[key][1]}" for key in settings}
    plot_generalization(
        values,
        {labels[k]: {m: curves[k][m] for m in metric_keys} for k in settings},
        spec["metrics"],
        os.path.join(out, "generalization.png"),
        train_range=spec["train_range"],
        fixed_value=spec["low"],
        xlabel=f"{param} ({unit})",
        title=f"{env_name}: generalization over {param} (mean ± 95% CI over {len(seeds)} seeds)",
    )
    plot_training_curves(
        {labels[k]: results[k] for k in settings},
        ["episode_return", spec["curve_metric"]],
        os.path.join(out, "training_curves.png"),
        marks={labels[k]: conv[k]["steps"]["mean"] for k in settings},
        title=f"{env_name}: training (mean ± std over {len(seeds)} seeds)",
    )
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(jsonable(summary), f, indent=2)
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(table_markdown(summary, spec))


def table_markdown(summary: dict, spec: dict) -> str:
    env, param, unit = summary["env"], summary["param"], summary["unit"]
    metrics = spec["metrics"] + spec["extra_metrics"]
    n = len(summary["seeds"])
    cfg = summary["config"]
    lo, hi = summary["train_range"]
    lines = [
        f"# Co-optimization study: {env}",
        "",
        f"Parameter `{param}`: training range {lo:g}–{hi:g} {unit}, fixed/low {summary['low']:g} {unit}, "
        f"high {summary['high']:g} {unit}. {n} seeds per setting (vmapped in one program each), "
        f"{cfg['num_envs']} envs, {summary['env_steps_per_seed']:,} env steps per seed. "
        f"Evaluation: deterministic policy, first episode of {summary['eval_envs']} envs per seed and {param} "
        f"value (same initial states for all); per-seed values are means over those envs. "
        f"Cells: mean ± 95% CI over seeds (t-distribution, n = {n}).",
        "",
    ]
    has_report = any(r["report"] for r in summary["table"])
    head = "| policy | trained on | evaluated at | " + " | ".join(lbl for _, lbl, _ in metrics) + " |"
    if has_report:
        head += " Unity report (reset s / reward) |"
    lines += [head, "|" + "---|" * (3 + len(metrics) + has_report)]
    for r in summary["table"]:
        s = summary["settings"][r["setting"]]
        trained = s["description"]
        cells = " | ".join(fmt(r["metrics"][m]) for m, _, _ in metrics)
        line = f"| {r['policy']} | {trained} | {r['value']:g} {unit} ({r['at']}) | {cells} |"
        if has_report:
            line += f" {r['report'][0]} s / {r['report'][1]} |" if r["report"] else " – |"
        lines.append(line)
    lines += ["", "## Observations", ""]
    if has_report:
        lines += [
            "(The report's prose swaps the policy numbers in A and B; the claims below follow its table "
            "and reasoning.)",
            "",
        ]
    for v in summary["verdicts"]:
        parts = []
        for m, label, better in spec["metrics"]:
            c = v["metrics"][m]
            a = next(r for r in summary["table"] if [r["setting"], r["at"]] == v["a"])["metrics"][m]
            b = next(r for r in summary["table"] if [r["setting"], r["at"]] == v["b"])["metrics"][m]
            overlap = {True: "95% CIs overlap", False: "95% CIs do not overlap", None: "CIs undefined"}[c["ci_overlap"]]
            parts.append(f"{label}: {claims_lib.describe(c)} ({fmt(a)} vs {fmt(b)}, {better} is better; {overlap})")
        name = "Extra" if v["name"] == "extra" else v["name"]
        lines.append(f"- **{name}** — {v['claim']}. " + "; ".join(parts) + ".")
    lines += [
        "",
        "## Convergence",
        "",
        "Env steps and wall-clock (including compilation; seeds of a setting share one program) until the "
        "training return, smoothed over 5% of the updates, reaches 90% of its own final return (mean of the "
        "last 10% of updates) and stays there to the end.",
        "",
        "| policy | final return | env steps to 90% | wall-clock to 90% (s) | training wall-clock (s) |",
        "|---|---|---|---|---|",
    ]
    for key, s in summary["settings"].items():
        c = s["convergence"]
        lines.append(
            f"| {s['policy']} {s['description']} | {fmt(ci95(c['final_return']))} | "
            f"{fmt(c['steps'], 4)} | {fmt(c['wall_s'])} | {s['train_wall_s']:.1f} |"
        )
    lines += [""] + [
        f'- **Claim "{c["claim"]}":** {claims_lib.describe(c)}' for c in summary.get("training_claims", [])
    ]
    sp = summary.get("speedup") or {}
    if sp and np.isfinite(sp["steps_ratio_co_opt_over_fixed"]):
        r = sp["steps_ratio_co_opt_over_fixed"]
        lines += [
            "",
            f"Co-optimization (1) needed {r:.2f}× the env steps of (2) to reach 90% "
            f"({(1 - r) * 100:+.0f}% {'faster' if r < 1 else 'slower'}; wall-clock ratio "
            f"{sp['wall_ratio_co_opt_over_fixed']:.2f}). The Unity report found (1) ~20% faster "
            "(25 vs 34 min).",
        ]
    lines += [
        "",
        "Files: `generalization.png` (metrics over " + param + ", training range shaded), "
        "`training_curves.png`, `results.json` (all numbers, per seed); run directories "
        + ", ".join(f"`{k}/`" for k in summary["settings"])
        + " (reload with `ppo_mjx.load_policy(dir, index=seed)`).",
    ]
    return "\n".join(lines) + "\n"


def plot_generalization(
    values: Sequence[float],
    curves: dict[str, dict[str, list[dict]]],
    metrics: Sequence[tuple],
    path: str,
    train_range: tuple[float, float] | None = None,
    fixed_value: float | None = None,
    xlabel: str = "",
    title: str = "",
):
    """One panel per metric: for each label, mean ± 95% CI (dicts from `ci95`) over `values`;
    the training range is shaded and the fixed training value marked, so extrapolation shows.

    curves: {label: {metric: [ci95 dict per value]}}; metrics: [(key, axis label, ...)].
    Saves to `path` and returns the matplotlib Figure (pyplot untouched: shows in notebooks)."""
    from matplotlib.figure import Figure  # no pyplot state: notebooks keep their backend

    x = np.asarray(values, float)
    fig = Figure(figsize=(5.5 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, (metric, label, *_) in zip(axes[0], metrics):
        if train_range is not None:
            ax.axvspan(*train_range, color="0.85", alpha=0.6, label="training range (random)")
        if fixed_value is not None:
            ax.axvline(fixed_value, color="0.4", ls=":", lw=1, label="fixed-mass training value")
        for name, by_metric in curves.items():
            mean = np.array([c["mean"] for c in by_metric[metric]], float)
            ci = np.array([c["ci"] for c in by_metric[metric]], float)
            ax.plot(x, mean, marker="o", ms=3, label=name)
            ax.fill_between(x, mean - np.nan_to_num(ci), mean + np.nan_to_num(ci), alpha=0.2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    return fig


def plot_training_curves(
    results: dict[str, runner.Result],
    metrics: Sequence[str],
    path: str,
    marks: dict[str, float] | None = None,
    title: str = "",
):
    """Panels of `metrics` vs env steps, mean ± std over seeds, one line per labelled Result;
    `marks` draws a dashed vertical line per label (e.g. steps to 90% of final return).
    Saves to `path` and returns the matplotlib Figure."""
    from matplotlib.figure import Figure  # no pyplot state: notebooks keep their backend

    fig = Figure(figsize=(5.5 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for i, (name, res) in enumerate(results.items()):
            if metric not in res.metrics:
                continue
            steps = res.metrics["env_steps"][0, 0]
            vals = res.metrics[metric][0]
            mean, std = logs.nanmean(vals, 0), logs.nanstd(vals, 0)
            (line,) = ax.plot(steps, mean, label=name)
            ax.fill_between(steps, mean - std, mean + std, alpha=0.2, color=line.get_color())
            if marks and name in marks and np.isfinite(marks[name]) and metric == "episode_return":
                ax.axvline(marks[name], color=line.get_color(), ls="--", lw=1)
        ax.set_xlabel("env steps")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title + " — dashed: 90% of own final return", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    return fig

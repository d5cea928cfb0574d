"""A sweep's files: config.json, metrics.csv, learning_curve.png, best.json, summary.json
and summary.md."""

from __future__ import annotations

import json
import os

import numpy as np

import envs
from experiments import claims
from experiments.sweep.analysis import summarize
from experiments.sweep.grid import point_label
from ppo_mjx import logs, provenance, runner


def write_outputs(
    out: str,
    env: str,
    grid: dict[str, list],
    seeds: list[int],
    metrics: dict[str, np.ndarray],
    splits: list[dict],
    name: str = "",
    threshold: float | None = None,
    static: bool = False,
    trained_in: tuple[str, list[int]] | None = None,
) -> dict:
    """summary.md/json and best.json for a trained grid (metrics [P, S, U]); returns the summary.
    A static grid's per-value runs (out/<label>/) and a grid trained inside a larger program
    (`trained_in` = (its run dir, its point index for each of ours)) also get a combined
    metrics.csv and learning_curve.png here."""
    summary = summarize(grid, metrics, threshold)
    summary["split"] = splits
    summary["static"] = static
    summary["trained_in"] = trained_in[0] if trained_in else None
    os.makedirs(out, exist_ok=True)
    P, best = len(next(iter(grid.values()))), summary["best_point"]
    if static or trained_in:
        rows = []
        if static:
            for i in range(P):
                rows += [
                    {**row, "point": i}
                    for row in logs.read_rows(os.path.join(out, point_label(grid, i), "metrics.csv"))
                ]
        else:
            ours = {u: i for i, u in enumerate(trained_in[1])}
            for row in logs.read_rows(os.path.join(trained_in[0], "metrics.csv")):
                if row["point"] in ours:
                    rows.append({**row, "point": ours[row["point"]]})
        logs.write_rows(os.path.join(out, "metrics.csv"), rows, append=False)
        labels = [point_label(grid, i) for i in range(P)]
        curve_metrics = ("episode_return",) + tuple(envs.get_class(env).CURVE_METRICS)
        logs.plot_curves(
            rows, os.path.join(out, "learning_curve.png"), labels, len(seeds), curve_metrics, title=name or env
        )
    if static:
        run_dir, index = os.path.join(out, point_label(grid, best)), 0
    elif trained_in:
        run_dir, index = trained_in[0], trained_in[1][best] * len(seeds)
    else:
        run_dir, index = out, best * len(seeds)
    trained = runner.Experiment.load(run_dir)
    trained_point = index // len(trained.seeds)
    with open(os.path.join(out, "best.json"), "w") as f:
        json.dump(
            {
                "point": best,
                "values": {k: v[best] for k, v in grid.items()},
                "run_dir": run_dir,
                "index": index,
                "config": trained.configs[trained_point].to_dict(),
                "env_options": trained.point_env_options(trained_point),
                "load": f"ppo_mjx.load_policy({run_dir!r}, index={index})",
            },
            f,
            indent=2,
        )
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(summary_markdown(name or env, grid, summary, len(seeds)))
    made = provenance.collect()
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(
            {"name": name or env, "env": env, "grid": grid, "seeds": seeds, **summary, "provenance": made},
            f,
            indent=1,
            default=float,
        )
    claims.save(
        os.path.join(out, "claims.json"),
        [{**t, "study": f"sweep: {name or env}"} for t in summary["test"]["tests"]],
        {f"sweep: {name or env}": {"dir": out, "provenance": made}},
    )
    return summary


def summary_markdown(title: str, grid: dict[str, list], summary: dict, num_seeds: int) -> str:
    fields = list(grid)
    head = "| " + " | ".join(fields) + " | final return (mean ± 95% CI) | n | success | steps to threshold | note |"
    lines = [
        f"# Sweep: {title}",
        "",
        f"Seeds per point: {num_seeds}. Final = mean of the last 10% of updates; ± is the 95% t-interval over "
        "seeds (sample sd, ddof 1), n the seeds it covers. "
        f"Threshold: return ≥ {summary['threshold']:.4g}."
        if summary["threshold"] is not None
        else "",
        "",
        head,
        "|" + "---|" * (len(fields) + 5),
    ]
    for p, pt in enumerate(summary["points"]):
        vals = " | ".join(runner.format_value(pt["values"][f]) for f in fields)
        succ = (
            f"{pt['final_success']:.2f}"
            if pt["final_success"] is not None and np.isfinite(pt["final_success"])
            else "–"
        )
        steps = f"{pt['steps_to_threshold']:,.0f}" if pt["steps_to_threshold"] else "not reached"
        ret = f"{pt['final_return_mean']:.4g} ± {pt['final_return_ci95']:.2g}"
        note = "**best**" if p == summary["best_point"] else ""
        if pt["diverged"]:
            bad = pt["diverged_seeds"]
            ok = num_seeds - len(bad)
            ret = (
                f"– (its {ok} finite seeds: {pt['finite_seeds_return_mean']:.4g}, sd {pt['finite_seeds_return_std']:.2g})"
                if ok
                else "–"
            )
            note = (
                f"**diverged (non-finite loss) in {len(bad)} of {num_seeds} seeds** (seed index {', '.join(map(str, bad))}; "
                f"from {pt['diverged_from_env_steps']:,.0f} env steps)"
            )
        lines.append(f"| {vals} | {ret} | {pt['n_seeds']} | {succ} | {steps} | {note} |")
    lines += ["", f"**Takeaway:** {summary['takeaway']}", ""]
    if summary["diverged"]:
        lines.append(f"Diverged points (excluded from the takeaway): {summary['diverged']}")
    splits = summary.get("split", [])
    if summary.get("trained_in"):
        lines.append(f"Trained inside one merged program with other grids ({summary['trained_in']}):")
    if splits:
        s = splits[0]
        lines.append(
            f"Execution: {s['runs']} runs per program on {s['devices']} device(s), "
            f"{s['memory_batches']} memory batch(es) of {s['runs_per_batch']} ({s['padded_runs']} padding), "
            f"{len(splits)} program(s)."
        )
    return "\n".join(lines) + "\n"

"""`python -m experiments.acceptance reach|lift|biped|pendulum`: the issues' learning targets, measured.

Trains the task's GPU preset under a wall-clock budget (compile included), checkpointing
every K updates, then evaluates every checkpoint with the deterministic (mean) policy on
`--eval-envs` fresh episodes and reports when the target was first met:

    reach: success >= 0.95 within 5 min   (hand within 2 cm and 0.1 rad at the episode's end)
    lift:  success >= 0.80 within 20 min  (cube within 5 cm of its target at the episode's end)
    biped: distance >= 10 m within 15 min (mean distance of 20 s episodes)
    pendulum: success >= 0.95 within 1 min (swings over the top; the campaign's tiny plan runs it)

Writes to --out: the run itself (config.json, metrics.csv with a wall_s column, checkpoints/,
learning_curve.png), acceptance.json, acceptance.md and acceptance.png (the target metric
and the training return against wall-clock). `--resume` continues a stopped run under the
same or a larger `--minutes` (its clock goes on); `--eval-only` re-evaluates an existing
run. Every checkpoint is kept (`--keep` does not apply).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import jax
import numpy as np

from experiments.bench import device_info
from ppo_mjx import cli, evaluate, logs, provenance, runner


@dataclasses.dataclass(frozen=True)
class Target:
    preset: str
    metric: str
    threshold: float
    minutes: float
    text: str


TARGETS = {
    "reach": Target("reach_gpu", "success", 0.95, 5.0, "success >= 95% within 5 min"),
    "lift": Target("lift_gpu", "success", 0.80, 20.0, "success >= 80% within 20 min"),
    "pendulum": Target("pendulum_gpu", "success", 0.95, 1.0, "swings over the top (success >= 95%) within 1 min"),
    "biped": Target("biped_gpu", "distance", 10.0, 15.0, "walks >= 10 m in a 20 s episode within 15 min"),
}


def evaluate_checkpoints(run_dir: str, num_envs: int, seed: int = 0) -> list[dict]:
    """Every checkpoint of `run_dir`, evaluated deterministically on `num_envs` first episodes
    (the same initial states for each): one row per checkpoint with update, env_steps, wall_s
    and each task metric's mean over runs and envs (plus `<metric>_per_run`)."""
    steps = runner.RunDir(run_dir).checkpoint_steps()
    if not steps:
        raise FileNotFoundError(f"no checkpoints in {run_dir!r}")
    logged = {
        int(r["update"]): r
        for r in logs.read_rows(os.path.join(run_dir, "metrics.csv"))
        if r["point"] == 0 and r["seed"] == 0
    }
    first = evaluate.load_policies(run_dir, step=steps[0])  # its env and config serve every step: one compile
    key = jax.random.PRNGKey(seed)
    rows = []
    for step in steps:
        batch = first if step == steps[0] else evaluate.load_policies(run_dir, step=step)
        out = evaluate.evaluate_at_params_jit(first.env, first.config, batch.params, batch.obs_stats, {}, key, num_envs)
        out = jax.device_get(out)  # each [R, 1, num_envs]
        row = {
            "update": step,
            "env_steps": logged.get(step, {}).get("env_steps"),
            "wall_s": logged.get(step, {}).get("wall_s"),
        }
        for name, values in out.items():
            per_run = logs.nanmean(values.reshape(values.shape[0], -1), 1)
            row[name] = float(logs.nanmean(per_run))
            row[f"{name}_per_run"] = [float(v) for v in per_run]
        rows.append(row)
    return rows


def sampled_final(policy: evaluate.Policy, num_envs: int, seed: int = 0) -> dict:
    """`policy` (the newest checkpoint's) with sampled (not mean) actions in `num_envs` envs for one
    episode length, from the first states `evaluate_checkpoints` uses: means over every episode
    that finished (an env whose episode ended early starts another), as
    {"episodes", "return", "length", **metrics}.
    Beside the deterministic rows it shows how much of the training policy's success its mean
    action keeps (lift on 2026-12-22: 0.21 deterministic against 0.54 sampled)."""
    steps = int(policy.env.episode_length)
    return evaluate.evaluate(policy, steps=steps, episodes=num_envs, deterministic=False, seed=seed)


def first_met(rows: list[dict], metric: str, threshold: float) -> dict | None:
    """The first evaluated checkpoint whose mean `metric` reaches `threshold` (NaN never does)."""
    return next((r for r in rows if r[metric] >= threshold), None)


def verdict(rows: list[dict], target: Target) -> tuple[dict | None, bool]:
    """(first checkpoint at the target, whether it came within the target's minutes)."""
    met = first_met(rows, target.metric, target.threshold)
    return met, met is not None and _known(met["wall_s"]) and met["wall_s"] <= target.minutes * 60


def write_report(
    out: str,
    task: str,
    target: Target,
    rows: list[dict],
    budget_min: float | None,
    note: str,
    by_yaw: list[dict] | None = None,
    gpu: dict | None = None,
    sampled: dict | None = None,
) -> dict:
    """acceptance.json / .md / .png in `out`; returns the JSON dict. `by_yaw`: the final
    reach policy's success by target yaw (`reach_feasibility.success_by_yaw`); `gpu`:
    `provenance.gpu_check()` before and after training ({"before": ..., "after": ...});
    `sampled`: the final policy with sampled actions (`sampled_final`), reported beside the
    deterministic verdict, never instead of it."""
    met, passed = verdict(rows, target)
    info = device_info()
    cfg = runner.RunDir(out).config()
    report = {
        "task": task,
        "env": cfg["env"],
        "preset": cfg.get("name"),
        "target": target.text,
        "metric": target.metric,
        "threshold": target.threshold,
        "minutes": target.minutes,
        "budget_minutes": budget_min,
        "passed": passed,
        "first_met": met,
        "final": rows[-1],
        "checkpoints": rows,
        **info,
        "device": f"{info['device']} ({info['platform']})",
        "note": note,
        "num_envs": cfg["configs"][0]["num_envs"],
        "seeds": cfg["seeds"],
        "by_yaw": by_yaw,
        "sampled_final": sampled,
        "gpu": gpu,
        "gpu_alone": gpu_alone(gpu),
    }
    with open(os.path.join(out, "acceptance.json"), "w") as f:
        json.dump(report, f, indent=1)
    with open(os.path.join(out, "acceptance.md"), "w") as f:
        f.write(markdown(report))
    plot(out, report)
    return report


def gpu_alone(gpu: dict | None) -> bool | None:
    """Whether the GPU ran nothing else before and after training (None: not checked)."""
    found = [g["exclusive"] for g in (gpu or {}).values()]
    if not found or None in found:
        return None
    return all(found)


def _gpu_sentence(report: dict) -> str:
    gpu = report.get("gpu") or {}
    if report.get("gpu_alone") is None:
        return (
            "Whether the GPU ran anything else: not checked"
            + (f" ({gpu['before'].get('note')})" if gpu.get("before", {}).get("note") else "")
            + "."
        )
    if report["gpu_alone"]:
        return "The GPU ran nothing else (nvidia-smi before and after training found no other process)."
    return "**The GPU was shared:** " + "; ".join(f"{when}: {provenance.gpu_words(g)}" for when, g in gpu.items()) + "."


def _known(x) -> bool:
    return x is not None and bool(np.isfinite(x))


def _minutes(seconds) -> str:
    return f"{seconds / 60:.2f}" if _known(seconds) else "–"


def _steps(steps) -> str:
    return f"{steps:,.0f}" if _known(steps) else "–"


def markdown(report: dict) -> str:
    m, met = report["metric"], report["first_met"]
    outcome = "**met**" if report["passed"] else "**not met**"
    when = (
        f"first at {_minutes(met['wall_s'])} min ({_steps(met['env_steps'])} env steps, update {met['update']})"
        if met
        else "not reached in the run"
    )
    lines = [
        f"# Acceptance: {report['task']} ({report['target']})",
        "",
        f"{outcome}: {m} ≥ {report['threshold']:g} {when}. Device: {report['device']}; jax {report['jax']}, "
        f"mujoco {report['mujoco']}; {report['date']}; {report['num_envs']} envs, preset `{report['preset']}`."
        + (f" {report['note']}" if report["note"] else ""),
        "",
        _gpu_sentence(report),
        "",
        "Wall-clock counts from the start of training, compile included. Each checkpoint is evaluated "
        "with the deterministic policy on fresh episodes (the same initial states for every checkpoint).",
        "",
        f"| update | env steps | wall-clock (min) | {m} | return |",
        "|---|---|---|---|---|",
    ]
    for r in report["checkpoints"]:
        lines.append(
            f"| {r['update']} | {_steps(r['env_steps'])} | {_minutes(r['wall_s'])} | {r[m]:.3g} | {r['return']:.4g} |"
        )
    sampled, final = report.get("sampled_final"), report["final"]
    if sampled:
        lines += [
            "",
            f"The final checkpoint (update {final['update']}) with sampled actions instead of the mean, "
            f"{sampled['episodes']} episodes from the same first states: {m} {sampled[m]:.3g} (deterministic "
            f"{final[m]:.3g}), return {sampled['return']:.4g} ({final['return']:.4g}). The verdict is the "
            "deterministic policy's.",
        ]
    if report.get("by_yaw"):
        from experiments.reach_feasibility import yaw_table

        lines += [
            "",
            "Where the final policy misses: its errors at the episode's last step, by the yaw of the "
            "target then held (deterministic policy, one episode per env).",
            "",
            yaw_table(report["by_yaw"]),
        ]
    return "\n".join(lines) + "\n"


def plot(out: str, report: dict) -> None:
    from matplotlib.figure import Figure

    m = report["metric"]
    rows = [r for r in report["checkpoints"] if _known(r["wall_s"])]
    fig = Figure(figsize=(11, 4))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot([r["wall_s"] / 60 for r in rows], [r[m] for r in rows], "o-", label="evaluation (deterministic)")
    ax1.axhline(report["threshold"], color="k", ls="--", lw=1, label=f"target {report['threshold']:g}")
    ax1.axvline(report["minutes"], color="r", ls=":", lw=1, label=f"{report['minutes']:g} min")
    ax1.set(xlabel="wall-clock (min, compile included)", ylabel=m, title=f"{report['task']}: {m}")
    ax1.legend(fontsize=8)
    train = logs.read_rows(os.path.join(out, "metrics.csv"))
    train = [r for r in train if r["point"] == 0 and r["seed"] == 0 and _known(r.get("wall_s"))]
    ax2.plot([r["wall_s"] / 60 for r in train], [r["episode_return"] for r in train], label="training episodes")
    ax2.plot([r["wall_s"] / 60 for r in rows], [r["return"] for r in rows], "o", label="evaluation")
    ax2.set(xlabel="wall-clock (min)", ylabel="episode return", title=report["device"])
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "acceptance.png"), dpi=110)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.acceptance", description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=sorted(TARGETS))
    cli.add_common(p)
    p.add_argument("--minutes", type=float, default=None, help="training budget (default: the target's)")
    p.add_argument("--eval-envs", type=int, default=1024)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue the stopped run in --out")
    p.add_argument("--eval-only", action="store_true", help="only evaluate the checkpoints of --out")
    p.add_argument("--note", default="", help="free text for the report (e.g. what else shared the GPU)")
    args = cli.parse_args(p, argv)
    target = TARGETS[args.task]
    args.preset = args.preset or target.preset
    args.checkpoint_every = args.checkpoint_every or 100
    out = args.out or os.path.join("runs", "acceptance", args.task)
    budget = args.minutes if args.minutes is not None else target.minutes
    if not (budget > 0 and np.isfinite(budget)):
        p.error(f"--minutes = {budget!r} is invalid; allowed: a finite number of minutes > 0")
    if args.eval_envs < 1:
        p.error(f"--eval-envs = {args.eval_envs} is invalid; allowed: an integer >= 1")
    if args.resume and not runner.RunDir(out).holds_run():
        p.error(f"--resume: {out!r} holds no run to continue; drop --resume to start one")
    gpu = None
    if not args.eval_only:
        gpu = {"before": provenance.gpu_check()}  # before JAX's first computation: this process holds no GPU yet
        exp = runner.Experiment.load(out) if args.resume else cli.new_experiment(args, [args.seed])
        resume = args.resume and not cli.restart_if_never_checkpointed(out)
        with cli.nothing_left_if_refused(out, resume):
            runner.run(
                exp,
                out,
                checkpoint_every=args.checkpoint_every,
                keep=0,
                resume=resume,
                progress=not args.no_progress,
                max_seconds=budget * 60,
            )
        gpu["after"] = provenance.gpu_check(own=True)  # this process holds the GPU now: only others count
    rows = evaluate_checkpoints(out, args.eval_envs, args.seed)
    final_policy = evaluate.load_policy(out)
    sampled = sampled_final(final_policy, args.eval_envs, args.seed)
    by_yaw = None
    if runner.Experiment.load(out).env == "franka_reach":
        from experiments.reach_feasibility import success_by_yaw

        by_yaw = success_by_yaw(final_policy, args.eval_envs, seed=args.seed)
    report = write_report(
        out, args.task, target, rows, args.minutes if args.eval_only else budget, args.note, by_yaw, gpu, sampled
    )
    print(markdown(report))
    print(f"[acceptance] wrote {out}/acceptance.json, acceptance.md, acceptance.png")


if __name__ == "__main__":
    cli.command(main)

"""`python -m experiments.fall_detection`: biped trained with and without fall detection
(Unity report, section 4.3 (2): with it, training needed ~20% of the time, i.e. ~5x faster).

    python -m experiments.fall_detection --out runs/fall-detection                 # GPU
    python -m experiments.fall_detection --tiny --out /tmp/fall                     # CPU smoke run
    python -m experiments.fall_detection --threshold 3 --metric distance

Settings: `with_detection` (`envs.make("biped", fall_detection=True)`: the episode ends once
the head drops below half its standing height) and `without_detection` (the episode always
runs its 20 s). Each setting's seeds train together as ONE vmapped `runner.run` call, in
--out/<setting>/, checkpointing `--snapshots` times along the way.

What is compared. The training returns of the two settings do not mean the same thing:
without detection an episode goes on after the fall (lying, sliding or crawling on the
floor), and its `distance` includes that. So every snapshot of both settings is evaluated
on the SAME env, the biped WITH fall detection (deterministic policy, first episode of
--eval-envs envs, same initial states for all), and the default metric is that episode's
`distance`: the distance walked before falling (or in 20 s). `--metric return` uses the
evaluation episode's return instead (also comparable, as both run on the same env).

Threshold (--threshold, in the metric's units; default: half of the better setting's final
mean). Per seed: the env steps and the wall-clock until the first snapshot at or above it;
mean +- 95% CI over the seeds that reached it (t-distribution), and the speedup ratio
without / with. Wall-clock: the setting's program's cumulative time per update (from the
runner's per-chunk `steps_per_s`; the first chunk includes compilation; checkpoint writes
excluded) and, per setting, the runner's total `Result.wall_s`.

Claim (registered): "fall detection makes training faster" (the report: ~5x), tested on the
wall-clock to the threshold per seed with the log-rank test; a seed that never reached the
threshold is censored at its run's end.

Writes to --out: fall_detection.md, fall_detection.png, results.json.
--tiny (or PPO_MJX_TINY=1): 2 seeds, 8 envs, 2 updates, 1 s episodes, 2 snapshots.
GPU defaults: preset biped_gpu cut to 1024 envs, 5 seeds, 12M env steps per seed, 20 snapshots.
Measured on one H100 at 4M steps per seed: 551k env steps/s per setting (5 x 1024 envs),
71 s of training per setting; with detection every seed passed 60 m by 1.5M steps, without
it none did by 4M. At 12M steps expect ~4-5 min for the study.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
from typing import Sequence

import jax
import numpy as np

import envs
from experiments import claims as claims_lib
from experiments.common import fmt, is_tiny, jsonable, tiny_config, wall_per_update
from experiments.stats import ci95
from ppo_mjx import cli, evaluate, logs, presets, provenance, runner
from ppo_mjx.config import PPOConfig

SETTINGS = {"with_detection": True, "without_detection": False}
LABELS = {"with_detection": "with fall detection", "without_detection": "without fall detection"}
METRICS = {
    "distance": "distance before falling (m)",
    "return": "evaluation return (fall-detection env)",
    "time_upright": "time before falling (s)",
}
GPU_DEFAULTS = dict(preset="biped_gpu", seeds=5, num_envs=1024, total_steps=12_000_000, snapshots=20, eval_envs=16)
TINY = dict(seeds=2, snapshots=2, eval_envs=2, env_options={"episode_seconds": 1.0})


def default_config(tiny: bool = False, preset: str | None = None, **overrides) -> PPOConfig:
    base = presets.get(preset or GPU_DEFAULTS["preset"])
    if base.env != "biped":
        raise ValueError(f"preset {preset!r} is for env {base.env!r}, not the biped")
    sizing = {k: GPU_DEFAULTS[k] for k in ("num_envs", "total_steps")}
    cfg = base.build_config(**({} if preset else sizing))
    if tiny:
        cfg = cfg.with_overrides(tiny_config(2))
    return cfg.with_overrides(overrides).validate()


def run_study(
    out: str | None = None,
    seeds: int | Sequence[int] | None = None,
    config: PPOConfig | None = None,
    tiny: bool | None = None,
    threshold: float | None = None,
    metric: str = "distance",
    snapshots: int | None = None,
    eval_envs: int | None = None,
    env_options: dict | None = None,
    progress: bool = True,
    max_parallel: int | None = None,
    eval_seed: int = 12345,
    prune: bool = True,
) -> dict:
    """Train both settings, evaluate their snapshots on the fall-detection env, write
    fall_detection.md, fall_detection.png and results.json into `out`; returns the results.
    `prune` deletes the intermediate checkpoints once evaluated (the final one stays)."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {sorted(METRICS)}, not {metric!r}")
    tiny = is_tiny(tiny)
    out = out or os.path.join("runs", "fall_detection")
    if seeds is None:
        seeds = TINY["seeds"] if tiny else GPU_DEFAULTS["seeds"]
    seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    config = (config or default_config(tiny)).validate()
    snapshots = int(snapshots or (TINY["snapshots"] if tiny else GPU_DEFAULTS["snapshots"]))
    eval_envs = int(eval_envs or (TINY["eval_envs"] if tiny else GPU_DEFAULTS["eval_envs"]))
    env_options = {**(TINY["env_options"] if tiny else {}), **(env_options or {})}
    if "fall_detection" in env_options:
        raise ValueError("'fall_detection' is what the study varies; do not pass it")
    U = config.num_updates
    every = max(1, math.ceil(U / snapshots))
    os.makedirs(out, exist_ok=True)
    print(
        f"[fall] biped: 2 settings x {len(seeds)} seeds (vmapped), {config.num_envs} envs x {U} updates = "
        f"{U * config.batch_size:,} env steps per seed; snapshots every {every} updates, "
        f"{eval_envs} evaluation envs each"
    )

    eval_env = envs.make("biped", fall_detection=True, **env_options)  # one for both: one evaluation program
    results, curves, snap_steps, snap_wall, eval_wall = {}, {}, {}, {}, {}
    for key in SETTINGS:
        results[key], curves[key], snap_steps[key], snap_wall[key], eval_wall[key] = train_and_evaluate(
            key,
            config,
            seeds,
            env_options,
            eval_env,
            every,
            snapshots,
            eval_envs,
            eval_seed,
            out,
            progress,
            max_parallel,
            prune,
        )
    summary = summarize(
        results,
        curves,
        snap_steps,
        snap_wall,
        eval_wall,
        metric,
        threshold,
        seeds,
        tiny,
        config,
        env_options,
        every,
        eval_envs,
        eval_seed,
        out,
    )
    plot(summary, results, os.path.join(out, "fall_detection.png"))
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(jsonable(summary), f, indent=2)
    with open(os.path.join(out, "fall_detection.md"), "w") as f:
        f.write(markdown(summary))
    return summary


def train_and_evaluate(
    key: str,
    config: PPOConfig,
    seeds: list[int],
    env_options: dict,
    eval_env: envs.MjxTask,
    every: int,
    snapshots: int,
    eval_envs: int,
    eval_seed: int,
    out: str,
    progress: bool = True,
    max_parallel: int | None = None,
    prune: bool = True,
):
    """Train one setting (its seeds vmapped, a checkpoint every `every` updates) and evaluate
    each snapshot on `eval_env` (the biped with fall detection) -> (Result, {metric: [K, S]}, env steps [K],
    wall-clock [K] of each snapshot, evaluation seconds)."""
    detect = SETTINGS[key]
    exp = runner.Experiment(
        env="biped",
        configs=[config],
        seeds=seeds,
        env_options={**env_options, "fall_detection": detect},
        name=f"biped {LABELS[key]}",
    )
    run_dir = os.path.join(out, key)
    U = config.num_updates
    res = runner.run(
        exp, run_dir, progress=progress, max_parallel=max_parallel, checkpoint_every=every, keep=snapshots + 2
    )
    sps = res.metrics["steps_per_s"][0, 0]
    print(
        f"[fall] trained {key} in {res.wall_s:.1f} s "
        f"({np.median(sps[1:] if sps.size > 1 else sps):,.0f} env steps/s after the first chunk)",
        flush=True,
    )
    steps = [s for s in runner.RunDir(run_dir).checkpoint_steps() if s <= U]
    batches = [evaluate.load_policies(run_dir, point=0, step=s) for s in steps]
    params = jax.tree.map(lambda *xs: np.concatenate(xs), *[b.params for b in batches])
    stats = jax.tree.map(lambda *xs: np.concatenate(xs), *[b.obs_stats for b in batches])
    t0 = time.time()
    ev = jax.device_get(
        evaluate.evaluate_at_params_jit(
            eval_env, config, params, stats, {}, jax.random.PRNGKey(eval_seed), eval_envs, None
        )
    )
    eval_s = time.time() - t0
    print(f"[fall] evaluated {len(steps)} snapshots of {key} in {eval_s:.1f} s", flush=True)
    K, S = len(steps), len(seeds)
    curves = {m: logs.nanmean(np.asarray(ev[m]), -1).reshape(K, S) for m in METRICS}  # [K, S]
    wall = wall_per_update(res)
    if prune:
        ckpt = runner.RunDir(run_dir).checkpoints
        for s in steps[:-1]:
            shutil.rmtree(os.path.join(ckpt, str(s)), ignore_errors=True)
    return res, curves, [int(s) * config.batch_size for s in steps], [float(wall[s - 1]) for s in steps], eval_s


def summarize(
    results: dict,
    curves: dict,
    snap_steps: dict,
    snap_wall: dict,
    eval_wall: dict,
    metric: str,
    threshold: float | None,
    seeds: list[int],
    tiny: bool,
    config: PPOConfig,
    env_options: dict,
    every: int,
    eval_envs: int,
    eval_seed: int,
    out: str,
) -> dict:
    """Per setting: env steps and wall-clock to the threshold per seed, finals, throughput,
    curves; and the speedup without / with detection (a lower bound if "without" never got there)."""
    U = config.num_updates
    finals = {key: float(logs.nanmean(curves[key][metric][-1])) for key in SETTINGS}
    auto = threshold is None
    if auto:
        best = max(finals.values())
        threshold = 0.5 * best if best > 0 else best
    per_setting = {}
    for key in SETTINGS:
        vals = curves[key][metric]  # [K, S]
        st, wl = [], []
        for s in range(vals.shape[1]):
            hit = np.flatnonzero(vals[:, s] >= threshold)
            st.append(float(snap_steps[key][hit[0]]) if len(hit) else float("nan"))
            wl.append(float(snap_wall[key][hit[0]]) if len(hit) else float("nan"))
        res = results[key]
        sps = res.metrics["steps_per_s"][0, 0]
        per_setting[key] = {
            "label": LABELS[key],
            "fall_detection": SETTINGS[key],
            "run_dir": os.path.join(out, key),
            "steps_to_threshold": {**ci95(st), "per_seed": st},
            "wall_to_threshold_s": {**ci95(wl), "per_seed": wl},
            "reached": int(np.isfinite(st).sum()),
            "seeds": len(seeds),
            "final": {m: {**ci95(curves[key][m][-1]), "per_seed": curves[key][m][-1].tolist()} for m in METRICS},
            "train_wall_s": float(res.wall_s),
            "eval_wall_s": float(eval_wall[key]),
            # throughput after the first chunk (which includes compilation)
            "steps_per_s": float(np.median(sps[1:] if sps.size > 1 else sps)),
            "curve": {
                "env_steps": snap_steps[key],
                "wall_s": snap_wall[key],
                **{m: curves[key][m].tolist() for m in METRICS},
            },
            "training_final_return": ci95(logs.nanmean(res.metrics["episode_return"][0, :, -max(1, U // 10) :], -1)),
        }
    w, wo = per_setting["with_detection"], per_setting["without_detection"]
    speedup = {}
    for k in ("steps_to_threshold", "wall_to_threshold_s"):
        a, b = w[k]["mean"], wo[k]["mean"]
        if np.isfinite(a) and np.isfinite(b) and a > 0:
            speedup[k] = {"ratio": b / a, "bound": "="}
        elif np.isfinite(a) and a > 0 and not np.isfinite(b):  # never reached without: a lower bound
            total = (
                U * config.batch_size
                if k == "steps_to_threshold"
                else wall_per_update(results["without_detection"])[-1]
            )
            speedup[k] = {"ratio": float(total) / a, "bound": ">"}
        else:
            speedup[k] = {"ratio": float("nan"), "bound": "?"}

    def censored(key):  # (wall-clock s, reached) per seed; a seed that never reached it: its run's end
        wall = np.asarray(per_setting[key]["wall_to_threshold_s"]["per_seed"], float)
        return np.where(np.isfinite(wall), wall, wall_per_update(results[key])[-1]), np.isfinite(wall).astype(float)

    (t_with, r_with), (t_without, r_without) = censored("with_detection"), censored("without_detection")
    claim = {
        **claims_lib.tested(
            "logrank", times_a=t_with, reached_a=r_with, times_b=t_without, reached_b=r_without, better="lower"
        ),
        "unit": "log hazard ratio of reaching the threshold, by wall-clock (evaluation excluded)",
        "claim": "fall detection makes training faster",  # as registered (experiments/claims_registry.py)
    }
    summary = {
        "metric": metric,
        "metric_label": METRICS[metric],
        "threshold": float(threshold),
        "claims": claims_lib.decide([claim]),
        "provenance": provenance.collect(),
        "threshold_auto": auto,
        "seeds": seeds,
        "tiny": tiny,
        "config": config.to_dict(),
        "env_options": env_options,
        "env_steps_per_seed": U * config.batch_size,
        "snapshot_every": every,
        "eval_envs": eval_envs,
        "eval_seed": eval_seed,
        "settings": per_setting,
        "speedup": speedup,
    }
    return summary


def markdown(summary: dict) -> str:
    n = len(summary["seeds"])
    thr = summary["threshold"]
    lines = [
        "# Fall detection: biped trained with and without it",
        "",
        f"{n} seeds per setting (vmapped in one program each), {summary['config']['num_envs']} envs, "
        f"{summary['env_steps_per_seed']:,} env steps per seed, a snapshot every {summary['snapshot_every']} updates. "
        f"Every snapshot of BOTH settings is evaluated on the biped WITH fall detection (deterministic policy, first "
        f"episode of {summary['eval_envs']} envs, same initial states), so the metric — **{summary['metric_label']}** — "
        "means the same for both; the training returns do not (without detection they include time on the floor).",
        "",
        f"Threshold: {summary['metric']} ≥ {thr:.4g}"
        + (" (auto: half of the better setting's final mean)." if summary["threshold_auto"] else "."),
        "Cells: mean ± 95% CI over the seeds that reached it (t-distribution). Wall-clock: the setting's program "
        "time up to that snapshot (first chunk includes compilation).",
        "",
        f"| setting | env steps to threshold | wall-clock to threshold (s) | reached | final {summary['metric']} | "
        "final time before falling (s) | training wall-clock (s) | throughput (steps/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, s in summary["settings"].items():
        lines.append(
            f"| {s['label']} | {fmt(s['steps_to_threshold'], 4)} | {fmt(s['wall_to_threshold_s'])} | "
            f"{s['reached']}/{s['seeds']} | {fmt(s['final'][summary['metric']])} | "
            f"{fmt(s['final']['time_upright'])} | {s['train_wall_s']:.1f} | {s['steps_per_s']:,.0f} |"
        )
    sp = summary["speedup"]
    words = []
    for k, name in (("steps_to_threshold", "env steps"), ("wall_to_threshold_s", "wall-clock")):
        r = sp.get(k, {})
        if r and np.isfinite(r["ratio"]):
            words.append(f"{name} {'≥' if r['bound'] == '>' else ''}{r['ratio']:.2f}×")
        else:
            words.append(f"{name} undetermined")
    lines += [
        "",
        f"**Speedup with fall detection** (without / with, to the threshold): {', '.join(words)}. "
        "The Unity report found ~5× (training converged in ~20% of the time)."
        + (
            " '≥': no seed reached the threshold without detection, so the ratio is a lower bound."
            if any(sp.get(k, {}).get("bound") == ">" for k in sp)
            else ""
        ),
        "",
        f'- **Claim "{summary["claims"][0]["claim"]}":** {claims_lib.describe(summary["claims"][0])}',
        "",
        "Files: `fall_detection.png` (metric vs env steps and vs wall-clock, threshold dashed; training return "
        "on each setting's own env), `results.json`; run directories `with_detection/`, `without_detection/` "
        "(final checkpoint: `ppo_mjx.load_policy(dir, index=seed)`).",
    ]
    return "\n".join(lines) + "\n"


def plot(summary: dict, results: dict, path: str):
    from matplotlib.figure import Figure  # no pyplot state: notebooks keep their backend

    metric = summary["metric"]
    fig = Figure(figsize=(16, 4))
    axes = fig.subplots(1, 3)
    for key, s in summary["settings"].items():
        vals = np.asarray(s["curve"][metric], float)  # [K, S]
        c = [ci95(v) for v in vals]
        mean = np.array([x["mean"] for x in c])
        ci = np.nan_to_num(np.array([x["ci"] for x in c]))
        for ax, xs in ((axes[0], s["curve"]["env_steps"]), (axes[1], s["curve"]["wall_s"])):
            (line,) = ax.plot(xs, mean, marker="o", ms=3, label=s["label"])
            ax.fill_between(xs, mean - ci, mean + ci, alpha=0.2, color=line.get_color())
        res = results[key]
        steps, ret = res.metrics["env_steps"][0, 0], res.metrics["episode_return"][0]
        m, sd = logs.nanmean(ret, 0), logs.nanstd(ret, 0)
        axes[2].plot(steps, m, label=s["label"])
        axes[2].fill_between(steps, m - sd, m + sd, alpha=0.2)
    for ax, xl in ((axes[0], "env steps"), (axes[1], "wall-clock (s, incl. compile)")):
        ax.axhline(summary["threshold"], color="0.3", ls="--", lw=1, label="threshold")
        ax.set_xlabel(xl)
        ax.set_ylabel(summary["metric_label"])
    axes[2].set_xlabel("env steps")
    axes[2].set_ylabel("training return (own env; not comparable)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"biped: fall detection (evaluated with fall detection; mean ± 95% CI over {len(summary['seeds'])} seeds)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    return fig


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.fall_detection", description=__doc__.split("\n\n")[0])
    cli.add_study_args(parser, "runs/fall_detection", str(GPU_DEFAULTS["seeds"]), "biped_gpu with the study's sizing")
    parser.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="threshold in the metric's units (default: half the better setting's final mean)",
    )
    parser.add_argument("--metric", default="distance", choices=sorted(METRICS))
    parser.add_argument("--snapshots", type=int, default=None, help="evaluated snapshots per run")
    parser.add_argument("--keep-checkpoints", action="store_true", help="keep every snapshot's checkpoint")
    args = cli.parse_args(parser, argv)
    tiny = is_tiny(True if args.tiny else None)
    cfg_over, env_opts = cli.config_overrides(args, "biped")
    config = default_config(tiny, args.preset, **cfg_over)
    if "fall_detection" in env_opts:
        raise ValueError("'fall_detection' is what the study varies; do not --set it")
    seeds = (TINY["seeds"] if tiny else GPU_DEFAULTS["seeds"]) if args.seeds is None else args.seeds
    cli.require("--seeds", seeds, seeds >= 2, "an integer >= 2 (the claim compares seeds)")
    if args.snapshots is not None:
        cli.require("--snapshots", args.snapshots, args.snapshots >= 1, "an integer >= 1")
    if args.threshold is not None:
        cli.require("--threshold", args.threshold, bool(np.isfinite(args.threshold)), "a finite number")
    if args.eval_envs is not None:
        cli.require("--eval-envs", args.eval_envs, args.eval_envs >= 1, "an integer >= 1")
    out = args.out or os.path.join("runs", "fall_detection")
    run_study(
        out,
        [args.seed + i for i in range(seeds)],
        config,
        tiny,
        args.threshold,
        args.metric,
        args.snapshots,
        args.eval_envs,
        env_opts,
        progress=not args.no_progress,
        max_parallel=args.max_parallel,
        prune=not args.keep_checkpoints,
    )
    print(open(os.path.join(out, "fall_detection.md")).read())
    print(
        f"[fall] wrote {out}: fall_detection.md, fall_detection.png, results.json, with_detection/, without_detection/"
    )


if __name__ == "__main__":
    cli.command(main)

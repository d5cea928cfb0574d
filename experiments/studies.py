"""`python -m experiments.studies reach|lift`: rerun report 1's five studies on a Franka task.

The studies are scheduler_preprocessor (KL-adaptive LR on/off x observation scaler on/off),
gamma, gae_lambda, learning_rate and clip_ratio, at the report's budget (skrl hyperparameters,
50 envs x 20,000 / 70,000 steps) with 5 seeds. Every field they vary is traced, so all
five grids are merged into one grid of distinct configs (the base config, shared by all
five, is trained once) and trained as ONE vmapped program in --out/all/; each study's
summary, curves and best.json are then cut from it into --out/<study>/. `--separate` runs
one program per study instead. `--max-minutes M` stops the merged program with a checkpoint
once its wall-clock passes M, and `--resume` (same arguments) continues it, so a long study
fits into time-limited jobs. `python -m experiments.report` collects the summaries into
docs/results.md.
"""

from __future__ import annotations

import argparse
import os
import sys

from experiments import sweep
from ppo_mjx import cli, presets
from ppo_mjx.config import SCHEDULES, PPOConfig

ORDER = ["scheduler_preprocessor", "gamma", "gae_lambda", "learning_rate", "clip_ratio"]
TASKS = {"reach": "reach_budget", "lift": "lift_budget"}
# Report 1's takeaways: the direction that "helped us".
# Report 1's claims as tests (experiments.claims): a trend over the grid, the grid's ends as
# named arms, or a factor's level against the other (mean over the other factor, by seed).
# "converges faster" is tested on each seed's env steps to the study's return threshold.
CLAIMS = {
    "scheduler_preprocessor": [
        ("factor", "lr_schedule", "kl_adaptive", "the KL-adaptive η-scheduler helped"),
        ("factor", "normalize_obs", True, "the standardising preprocessor helped"),
    ],
    "gamma": [("trend", "higher", None, "higher γ helped")],
    "gae_lambda": [("trend", "higher", None, "higher λ helped")],
    "learning_rate": [
        ("trend", "higher", None, "higher η helped"),
        ("faster", "higher", None, "higher η converges faster"),
    ],
    "clip_ratio": [("ends", "lower", None, "low ε helped (lowest against highest ε)")],
}
REPORT_TAKEAWAYS = {
    "scheduler_preprocessor": (
        "best",
        "the KL-adaptive η-scheduler and the standardising preprocessor might have helped",
        {"lr_schedule": "kl_adaptive", "normalize_obs": True},
    ),
    "gamma": ("higher", "high γ considers long-term rewards and helped", None),
    "gae_lambda": ("higher", "high λ reduces bias and helped", None),
    "learning_rate": ("higher", "high η converges faster and helped", None),
    "clip_ratio": ("lower", "low ε mitigates noisy estimates and helped", None),
}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.studies", description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=sorted(TASKS))
    p.add_argument("--only", default=",".join(ORDER), help="comma-separated subset of " + ",".join(ORDER))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", default=None)
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--total-steps", type=int, default=None)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config field or env option of every study's base run (e.g. gamma=0.99, curriculum=true)",
    )
    p.add_argument("--max-parallel", type=int, default=None)
    p.add_argument("--separate", action="store_true", help="one compiled program per study instead of one for all")
    cli.add_time_budget(p)
    args = cli.parse_args(p, argv)
    preset = presets.get(TASKS[args.task])
    try:
        over, env_options = cli.config_overrides(args, preset.env)
        base = preset.build_config(**over).validate()
        budget = cli.time_budget(args)
        if args.separate and (budget is not None or args.resume):
            raise ValueError("--max-minutes / --resume train the merged program in parts; not with --separate")
    except ValueError as e:
        sys.exit(f"error: {e}")
    out = args.out or os.path.join("runs", "studies", args.task)
    studies = args.only.split(",")
    unknown = [s for s in studies if s not in ORDER]
    if unknown:
        sys.exit(f"error: --only: unknown studies {unknown}; allowed: {','.join(ORDER)}")
    grids = {study: sweep.grid_for(study, None) for study in studies}
    seeds = list(range(args.seeds))
    if args.separate:
        for study in studies:
            sweep.sweep(
                preset.env,
                base,
                grids[study],
                seeds,
                os.path.join(out, study),
                env_options,
                name=f"{study} on {preset.env}",
                max_parallel=args.max_parallel,
            )
    else:
        union, members = merge_grids(base, grids)
        run_dir = os.path.join(out, "all")
        print(
            f"[studies] {len(studies)} studies = {len(union[next(iter(union))])} distinct configs x {len(seeds)} seeds "
            f"in one program -> {run_dir}"
        )
        name = f"all studies on {preset.env}"
        try:
            trained = sweep.train_grid(
                preset.env,
                base,
                union,
                seeds,
                run_dir,
                env_options,
                name,
                max_parallel=args.max_parallel,
                max_seconds=budget,
                resume=args.resume,
            )
        except sweep.PartsError as e:
            sys.exit(f"error: {e}")
        if trained is None:
            return
        metrics, splits, _ = trained
        sweep.write_outputs(run_dir, preset.env, union, seeds, metrics, splits, name)
        for study in studies:
            sweep.write_outputs(
                os.path.join(out, study),
                preset.env,
                grids[study],
                seeds,
                {k: v[members[study]] for k, v in metrics.items()},
                splits,
                f"{study} on {preset.env}",
                trained_in=(run_dir, members[study]),
            )
    for study in studies:
        print(open(os.path.join(out, study, "summary.md")).read())


def merge_grids(base: PPOConfig, grids: dict[str, dict[str, list]]) -> tuple[dict[str, list], dict[str, list[int]]]:
    """Several traced grids -> (one grid over the union of their fields holding each distinct
    config once, {study: the union point of each of its points}). Fields a study does not
    vary take the base config's value, so the base config shared by all studies is one point."""
    fields = list(dict.fromkeys(f for g in grids.values() for f in g))
    names = {v: k for k, v in SCHEDULES.items()}
    base_values = {f: names[getattr(base, f)] if f == "lr_schedule" else getattr(base, f) for f in fields}
    union: dict[str, list] = {f: [] for f in fields}
    index: dict[tuple, int] = {}
    members: dict[str, list[int]] = {}
    for study, grid in grids.items():
        members[study] = []
        for i in range(len(next(iter(grid.values())))):
            point = {**base_values, **{f: grid[f][i] for f in grid}}
            key = tuple(getattr(base.with_overrides({f: point[f]}), f) for f in fields)  # canonical values
            if key not in index:
                index[key] = len(index)
                for f in fields:
                    union[f].append(point[f])
            members[study].append(index[key])
    return union, members


if __name__ == "__main__":
    cli.command(main)

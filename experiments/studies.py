"""`python -m experiments.studies reach|lift`: rerun report 1's five studies on a Franka task.

Each study is one `experiments.sweep` (one vmapped program for its whole grid x seeds):
scheduler_preprocessor (KL-adaptive LR on/off x observation scaler on/off), gamma,
gae_lambda, learning_rate and clip_ratio, with the skrl preset of the task and 5 seeds.
Outputs go to --out/<study>/; `python -m experiments.report` collects them into
docs/results.md.
"""
from __future__ import annotations

import argparse
import os

from experiments import sweep
from ppo_mjx import cli, presets

ORDER = ["scheduler_preprocessor", "gamma", "gae_lambda", "learning_rate", "clip_ratio"]
TASKS = {"reach": "reach_skrl", "lift": "lift_skrl"}
# Report 1's takeaways: the direction that "helped us".
REPORT_TAKEAWAYS = {
    "scheduler_preprocessor": ("best", "the KL-adaptive η-scheduler and the standardising preprocessor might have helped",
                               {"lr_schedule": "kl_adaptive", "normalize_obs": True}),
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
    p.add_argument("--set", action="append", default=[])
    p.add_argument("--max-parallel", type=int, default=None)
    args = p.parse_args(argv)
    preset = presets.get(TASKS[args.task])
    over, env_options = cli.split_overrides(args.set, preset.env)
    if args.num_envs:
        over["num_envs"] = args.num_envs
    if args.total_steps:
        over["total_steps"] = args.total_steps
    base = preset.build_config(**over).validate()
    out = args.out or os.path.join("runs", "studies", args.task)
    for study in args.only.split(","):
        grid = sweep.grid_for(study, None)
        sweep.sweep(preset.env, base, grid, list(range(args.seeds)), os.path.join(out, study), env_options,
                    name=f"{study} on {preset.env}", max_parallel=args.max_parallel)
        print(open(os.path.join(out, study, "summary.md")).read())


if __name__ == "__main__":
    main()

"""`python -m experiments.co_optimization {pendulum,biped}`: the Unity report's
co-optimization study (section 6) with statistics over seeds; the protocol, metrics and
sizes are in the package's doc (experiments/co_optimization/__init__.py)."""

from __future__ import annotations

import argparse
import os

from experiments.co_optimization.spec import GPU_SEEDS, SETTINGS, SPECS, TINY_SEEDS, default_config, setting_options
from experiments.co_optimization.study import run_study
from experiments.common import is_tiny
from ppo_mjx import cli


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.co_optimization", description=__doc__.split("\n\n")[0])
    parser.add_argument("env", choices=sorted(SPECS))
    cli.add_study_args(
        parser,
        "runs/co_optimization-ENV",
        f"{GPU_SEEDS}; tiny {TINY_SEEDS}",
        "pendulum_gpu / biped_gpu with the study's sizing",
    )
    parser.add_argument("--values", default=None, help="comma-separated masses for the generalization curve")
    parser.add_argument("--no-extra", action="store_true", help="skip the extra setting (5)")
    parser.add_argument("--resume", action="store_true", help="continue the stopped study in --out (same arguments)")
    args = cli.parse_args(parser, argv)
    tiny = is_tiny(True if args.tiny else None)
    cfg_over, env_opts = cli.config_overrides(args, args.env)
    config = default_config(args.env, tiny, args.preset, **cfg_over)
    seeds = (TINY_SEEDS if tiny else GPU_SEEDS) if args.seeds is None else args.seeds
    cli.require("--seeds", seeds, seeds >= 2, "an integer >= 2 (the claims compare seeds)")
    values = cli.number_list("--values", args.values, low=0.0) if args.values is not None else None
    if args.eval_envs is not None:
        cli.require("--eval-envs", args.eval_envs, args.eval_envs >= 1, "an integer >= 1")
    out = args.out or os.path.join("runs", f"co_optimization-{args.env}")
    if args.resume and not os.path.isdir(out):
        raise ValueError(f"--resume: {out!r} holds no study to continue; drop --resume to start one")
    for key in SETTINGS:
        setting_options(args.env, key, env_opts)
    run_study(
        args.env,
        out,
        [args.seed + i for i in range(seeds)],
        config,
        tiny,
        env_opts,
        values,
        args.eval_envs,
        extra=not args.no_extra,
        progress=not args.no_progress,
        max_parallel=args.max_parallel,
        resume=args.resume,
    )
    print(open(os.path.join(out, "table.md")).read())
    print(
        f"[co-opt] wrote {out}: table.md, generalization.png, training_curves.png, results.json, "
        + ", ".join(f"{k}/" for k in SETTINGS if not (args.no_extra and k == "random_blind"))
    )

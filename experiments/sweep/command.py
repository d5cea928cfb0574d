"""`python -m experiments.sweep PARAM`: a hyperparameter study whose whole grid x seeds
trains as one compiled, vmapped program (sharded across devices when there are several);
the package's doc (experiments/sweep/__init__.py) lists the commands and outputs."""

from __future__ import annotations

import argparse
import os

import numpy as np

from experiments.sweep.grid import (
    DEFAULT_PRESET,
    STUDIES,
    grid_for,
    list_text,
    options_markdown,
    parse_axes,
    parse_values,
    resolve_axis,
)
from experiments.sweep.train import grid_configs, sweep
from ppo_mjx import cli, presets


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.sweep", description=__doc__.split("\n\n")[0])
    parser.add_argument("param", nargs="?", help="config field, env option (--list --env NAME), or study name")
    parser.add_argument("--values", default=None, help="comma-separated grid values")
    parser.add_argument(
        "--grid",
        nargs="+",
        default=None,
        metavar="KEY=V1,V2",
        help="several axes, trained over their product: config fields and env options",
    )
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--threshold", type=float, default=None, help="return threshold for 'steps to threshold'")
    parser.add_argument(
        "--list",
        action="store_true",
        help="print every sweepable parameter with its default grid (with --env: the env's options)",
    )
    parser.add_argument(
        "--markdown",
        default=None,
        metavar="PATH",
        help="with --list: write every preset, field and env option as markdown to PATH (docs/options.md)",
    )
    cli.add_common(parser)
    cli.add_time_budget(parser)
    args = cli.parse_args(parser, argv)
    if args.list and args.markdown:
        with open(args.markdown, "w") as f:
            f.write(options_markdown())
        print(f"[sweep] wrote {args.markdown}")
        return
    if args.list or not (args.param or args.grid):
        print(list_text(args.env or (presets.get(args.preset).env if args.preset else None)))
        return
    if args.param and args.grid:
        raise ValueError("give one PARAM (with --values) or --grid KEY=V1,V2 ..., not both")
    if not (args.preset or args.env):
        args.preset = DEFAULT_PRESET
        print(f"[sweep] no --preset or --env: preset {DEFAULT_PRESET} ({presets.get(DEFAULT_PRESET).description})")
    env, base, env_options = cli.build(args)
    if args.grid:
        grid = parse_axes(args.grid, env)
    else:
        key = args.param if args.param in STUDIES else resolve_axis(args.param, env)
        grid = grid_for(args.param, None if args.values is None else parse_values(key, args.values), env)
    what = args.param or " x ".join(grid)
    out = args.out or os.path.join("runs", f"sweep-{args.param or '-'.join(grid)}-{env}")
    cli.require("--seeds", args.seeds, args.seeds >= 1, "an integer >= 1")
    if args.threshold is not None:
        cli.require("--threshold", args.threshold, bool(np.isfinite(args.threshold)), "a finite number")
    seeds = [args.seed + i for i in range(args.seeds)]
    for cfg in grid_configs(base, grid):  # validate every point before compiling
        cfg.validate()
    budget = cli.time_budget(args)
    summary = sweep(
        env,
        base,
        grid,
        seeds,
        out,
        env_options,
        name=f"{what} on {env}",
        threshold=args.threshold,
        max_parallel=args.max_parallel,
        progress=not args.no_progress,
        max_seconds=budget,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        keep=args.keep,
    )
    if summary is None:
        return
    print(open(os.path.join(out, "summary.md")).read())
    print(
        f"[sweep] wrote {out}: config.json, metrics.csv, learning_curve.png, summary.md, best.json, tb/, checkpoints/"
    )

"""Training a grid: every point x seed as one vmapped program (a static axis: one program
per value), resumable, sharded across devices."""

from __future__ import annotations

import json
import os

import numpy as np

from experiments.sweep.grid import is_static
from experiments.sweep.outputs import write_outputs
from ppo_mjx import checkpoint, cli, runner
from ppo_mjx.config import PPOConfig


class PartsError(ValueError):
    """A grid that cannot be trained in parts as asked (raised before anything compiles)."""


def sweep(
    env: str,
    base: PPOConfig,
    grid: dict[str, list],
    seeds: list[int],
    out: str,
    env_options=None,
    name: str = "",
    threshold: float | None = None,
    max_parallel: int | None = None,
    progress: bool = True,
    devices=None,
    max_seconds: float | None = None,
    resume: bool = False,
    checkpoint_every: int | None = None,
    keep: int | None = None,
) -> dict | None:
    """Train the grid and write all outputs; returns the summary dict, or None when
    `max_seconds` stopped the training first (`resume=True` continues it)."""
    trained = train_grid(
        env,
        base,
        grid,
        seeds,
        out,
        env_options,
        name,
        max_parallel,
        progress,
        devices,
        max_seconds=max_seconds,
        resume=resume,
        checkpoint_every=checkpoint_every,
        keep=keep,
    )
    if trained is None:
        return None
    metrics, splits, static = trained
    return write_outputs(out, env, grid, seeds, metrics, splits, name, threshold, static=static)


def train_grid(
    env: str,
    base: PPOConfig,
    grid: dict[str, list],
    seeds: list[int],
    out: str,
    env_options=None,
    name: str = "",
    max_parallel: int | None = None,
    progress: bool = True,
    devices=None,
    max_seconds: float | None = None,
    resume: bool = False,
    checkpoint_every: int | None = None,
    keep: int | None = None,
):
    """Train the grid into `out` -> (metrics {name: [P, S, U]}, execution splits, static?).

    A grid of traced fields can be trained in parts: `max_seconds` stops it with a checkpoint
    (returning None), and `resume=True` continues the run in `out`, which must hold the same
    experiment; the metrics then come from its metrics.csv, all updates included. Checkpoints
    come every `checkpoint_every` updates and by the runner's wall-clock cadence, so a killed
    or interrupted sweep resumes too. An `out` that holds another run is refused."""
    if resume and cli.restart_if_never_checkpointed(out):
        resume = False
    if not resume:
        runner.RunDir(out).refuse_existing()
    configs = grid_configs(base, grid)
    static = [f for f in grid if is_static(f, env)]
    if static and (max_seconds is not None or resume):
        raise PartsError(f"a time budget and --resume need a grid of traced fields; {static} are static")
    if static:
        # every point's env options are checked before the first program compiles
        runner.Experiment(env=env, configs=configs, seeds=seeds, env_options=env_options or {}, grid=grid).make_envs(
            one_program=False
        )
        print(f"[sweep] {static} static: {len(configs)} separate compiled programs, run one after another")
        results = []
        for i, cfg in enumerate(configs):
            sub = {f: [grid[f][i]] for f in grid}
            exp = runner.Experiment(
                env=env, configs=[cfg], seeds=seeds, env_options=env_options or {}, grid=sub, name=name
            )
            results.append(
                runner.run(
                    exp,
                    os.path.join(out, exp.labels[0]),
                    max_parallel=max_parallel,
                    progress=progress,
                    devices=devices,
                    checkpoint_every=checkpoint_every,
                    keep=keep,
                )
            )
    else:
        exp = runner.Experiment(
            env=env, configs=configs, seeds=seeds, env_options=env_options or {}, grid=grid, name=name
        )
        saved, current = (
            runner.Experiment.load(out).to_json() if resume else None,
            json.loads(json.dumps(exp.to_json())),
        )
        if resume and saved != current:
            diffs = [
                d.replace(": checkpoint ", ": config.json ").replace(", this run ", ", these arguments ")
                for d in runner._differences(saved, current)
            ]
            raise PartsError(
                f"--resume: {out} holds a different experiment: {'; '.join(diffs[:6])}"
                f"{' ...' if len(diffs) > 6 else ''}; resume with the same arguments, or start a new --out"
            )
        print(f"[sweep] {len(configs)} points x {len(seeds)} seeds = {len(configs) * len(seeds)} runs in one program")
        with cli.nothing_left_if_refused(out, resume):
            result = runner.run(
                exp,
                out,
                max_parallel=max_parallel,
                progress=progress,
                devices=devices,
                max_seconds=max_seconds,
                resume=resume,
                checkpoint_every=checkpoint_every,
                keep=keep,
            )
        done, total = checkpoint.latest_step(os.path.join(out, "checkpoints")), configs[0].num_updates
        if done < total:
            print(f"[sweep] stopped at update {done}/{total} (time budget); --resume continues it")
            return None
        if resume:  # this part's history only: the whole run is in metrics.csv
            return runner.logged_metrics(out, exp), [result.split], False
        results = [result]
    metrics = {k: np.concatenate([r.metrics[k] for r in results], 0) for k in results[0].metrics}
    return metrics, [r.split for r in results], bool(static)


def grid_configs(base: PPOConfig, grid: dict[str, list]) -> list[PPOConfig]:
    """One config per grid point: `base` with the point's config fields (env options left out)."""
    fields = [f for f in grid if runner.is_config_field(f)]
    return [base.with_overrides({f: grid[f][i] for f in fields}) for i in range(len(next(iter(grid.values()))))]

"""`python -m experiments.sweep PARAM`: a hyperparameter study whose whole grid x seeds
trains as one compiled, vmapped program (sharded across devices when there are several).

    python -m experiments.sweep gamma                    # the default study: preset pendulum_pump, 5 x 3 runs
    python -m experiments.sweep gamma --env pendulum --seeds 4 --out runs/gamma
    python -m experiments.sweep scheduler_preprocessor --preset reach_skrl --seeds 5
    python -m experiments.sweep reward_weights.lifting_object --values 5,15,30 --env franka_lift
    python -m experiments.sweep --grid reward_weights.lifting_object=5,15 entropy_coef=0.001,0.006 --env franka_lift
    python -m experiments.sweep --list [--env NAME]

A parameter is a PPOConfig field (or alias) or an env option of the env (`--list --env
NAME`): reward weights, thresholds and physical parameters are traced like the config's
traced fields, so a grid mixing them is still one program.

Writes to --out: config.json (every grid point's config), metrics.csv (per point, seed
and update), learning_curve.png (mean +- std over seeds), tb/<point>/ (TensorBoard),
checkpoints/ (final params of every point; `ppo_mjx.load_policy(out, index=best)`),
best.json and summary.md. A static parameter (shapes, loop counts) cannot be vmapped:
each value is then its own compiled program, run one after another, in out/<value>/.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

import numpy as np
from scipy import stats as scipy_stats

import envs
from experiments import claims
from experiments.stats import ci95
from ppo_mjx import checkpoint, cli, logs, presets, provenance, runner
from ppo_mjx.config import ALIASES, SCHEDULES, PPOConfig

# Default grids spanning the reports' ranges (Unity report's "typical range" appendix).
DEFAULT_GRIDS: dict[str, list] = {
    "gamma": [0.8, 0.9, 0.95, 0.99, 0.995],
    "gae_lambda": [0.9, 0.93, 0.95, 0.98],
    "learning_rate": [1e-5, 3e-5, 1e-4, 3e-4, 1e-3],
    "clip_ratio": [0.1, 0.2, 0.3],
    "entropy_coef": [1e-4, 1e-3, 1e-2],
    "value_clip": [0.0, 0.1, 0.2, 0.5],
    "value_coef": [0.5, 1.0, 2.0],
    "kl_threshold": [0.0, 0.01, 0.02, 0.05],
    "max_grad_norm": [0.0, 0.5, 1.0, 5.0],
    "kl_target": [0.005, 0.01, 0.02],
    "lr_schedule": ["constant", "linear", "kl_adaptive"],
    "normalize_obs": [False, True],
    "normalize_value": [False, True],
    "reward_scale": [0.01, 0.1, 1.0],
    "bootstrap_truncation": [False, True],
    # static: one compiled program per value
    "num_envs": [256, 1024, 4096],
    "rollout_length": [16, 24, 32, 64],
    "num_epochs": [3, 5, 8],
    "num_minibatches": [2, 4, 8],
    "policy_hidden": ["64,64", "128,128", "256,128,64"],
    "value_hidden": ["64,64", "128,128", "256,128,64"],
}
# What `python -m experiments.sweep PARAM` trains without --preset or --env: a task whose
# outcome depends on the learner's settings within minutes on a CPU (at the env's default
# 0.1 kg, every γ swings the pendulum up from the first updates).
DEFAULT_PRESET = "pendulum_pump"
# Named studies: a product grid over several fields.
STUDIES: dict[str, dict[str, list]] = {
    "scheduler_preprocessor": {"lr_schedule": ["constant", "kl_adaptive"], "normalize_obs": [False, True]},
}
WORDS = {"gamma": "γ", "gae_lambda": "λ", "learning_rate": "η", "clip_ratio": "ε", "entropy_coef": "entropy"}


def product_grid(axes: dict[str, list]) -> dict[str, list]:
    """{field: [values]} per axis -> {field: [value per point]} over their product, the last
    axis fastest."""
    names = list(axes)
    mesh = np.array(np.meshgrid(*[np.arange(len(axes[n])) for n in names], indexing="ij")).reshape(len(names), -1)
    return {n: [axes[n][i] for i in mesh[k]] for k, n in enumerate(names)}


def resolve_axis(param: str, env: str | None = None) -> str:
    """A grid axis' key: the PPOConfig field of a name or alias, or an env option of `env`
    ("lift_height", "mass", "reward_weights.TERM"). Unknown names raise listing the valid ones."""
    try:
        return PPOConfig.resolve(param)
    except ValueError:
        pass
    if env is not None:
        cls = envs.get_class(env)
        if param.startswith("reward_weights."):
            term = param.split(".", 1)[1]
            if term in cls.REWARD_WEIGHTS:
                return param
            raise ValueError(f"unknown reward term {term!r} of env {env!r}; terms: {sorted(cls.REWARD_WEIGHTS)}")
        if param in envs.option_names(env) and param != "reward_weights":
            return param
    env_names = (
        (
            f"; env options of {env!r}: {sorted(envs.option_names(env) - {'reward_weights'})} and "
            f"reward_weights.TERM for TERM in {sorted(envs.get_class(env).REWARD_WEIGHTS)}"
        )
        if env
        else ""
    )
    known = (
        list(PPOConfig.traced_fields() + PPOConfig.static_fields())
        + list(ALIASES)
        + list(STUDIES)
        + (sorted(envs.option_names(env)) if env else [])
    )
    raise ValueError(
        f"unknown sweep parameter {param!r}{cli.did_you_mean(param, known)}; config fields: {sorted(PPOConfig.traced_fields() + PPOConfig.static_fields())} "
        f"(aliases: {sorted(ALIASES)}), studies: {sorted(STUDIES)}{env_names}"
    )


def is_static(key: str, env: str) -> bool:
    """Whether grid key `key` (resolved) fixes the program's structure: one program per value."""
    return key in PPOConfig.static_fields() if runner.is_config_field(key) else not envs.get_class(env).is_traced(key)


def grid_for(param: str, values: list | None, env: str | None = None) -> dict[str, list]:
    """{key: [value per point]} for a config field/alias, an env option of `env`, or a named study."""
    if param in STUDIES:
        return product_grid(STUDIES[param])
    field = resolve_axis(param, env)
    if values is None:
        if field not in DEFAULT_GRIDS:
            raise ValueError(f"no default grid for {field!r}; pass --values")
        values = DEFAULT_GRIDS[field]
    if not values:
        raise ValueError(f"the grid of {field!r} is empty; pass --values V1,V2,...")
    return {field: list(values)}


def parse_axes(texts: list[str], env: str) -> dict[str, list]:
    """--grid KEY=V1,V2 ... -> their product grid {key: [value per point]}."""
    axes = {}
    for text in texts:
        key, sep, values = text.partition("=")
        if not sep or not values:
            raise ValueError(f"--grid expects KEY=V1,V2,..., got {text!r}")
        field = resolve_axis(key, env)
        if field in axes:
            raise ValueError(f"--grid names {field!r} twice")
        axes[field] = parse_values(field, values)
    return product_grid(axes)


def parse_values(field: str, text: str) -> list:
    """Comma-separated grid values (";"-separated for the hidden sizes, whose values hold commas)."""
    if field in ("policy_hidden", "value_hidden"):
        return [v.replace("x", ",") for v in text.split(";") if v]
    if not text:
        return []
    parts = text.split(",")
    for i, v in enumerate(parts, 1):
        if not v.strip():
            raise ValueError(f"--values {text!r}: element {i} is empty; allowed: comma-separated values")
        if (why := cli.unusable_number(v)) is not None:
            raise ValueError(f"--values {text!r}: element {i} is invalid: {why}; allowed: a finite number or a name")
    return [cli.parse_value(v) for v in parts]


def list_text(env: str | None = None) -> str:
    """Every sweepable config field with its kind and default grid; with `env`, also every
    option of that env with its kind and default."""
    lines = ["parameter            kind    default grid"]
    for field, values in DEFAULT_GRIDS.items():
        kind = "static" if field in PPOConfig.static_fields() else "traced"
        lines.append(f"{field:20s} {kind:7s} {', '.join(map(str, values))}")
    for name, fields in STUDIES.items():
        lines.append(f"{name:20s} study   " + " x ".join(f"{k} {v}" for k, v in fields.items()))
    if env is None:
        lines += ["", "env options: --list --env NAME (envs: " + ", ".join(envs.names()) + ")"]
        return "\n".join(lines)
    rows = envs.describe_options(env)
    width = max(len(r[0]) for r in rows)
    lines += [
        "",
        f"env options of {env} (traced: swept inside one program; static: one program per value)",
        f"{'option':{width}s} kind    default",
    ]
    lines += [f"{name:{width}s} {kind:7s} {runner.format_value(default)}" for name, kind, default in rows]
    return "\n".join(lines)


def options_markdown() -> str:
    """docs/options.md: every preset, every sweepable config field, and every env's options,
    each with its kind (traced: varies inside one program; static: one program per value) and
    default, generated from the code (`python -m experiments.sweep --list --markdown docs/options.md`)."""
    lines = [
        "# Presets, config fields and env options",
        "",
        "Generated by `python -m experiments.sweep --list --markdown docs/options.md` "
        "(a test checks it is current). *Traced* values vary inside one compiled program; "
        "*static* ones run one program per value.",
        "",
        "## Presets (`--preset NAME`)",
        "",
        "| preset | env | description |",
        "|---|---|---|",
    ]
    lines += [f"| `{n}` | {p.env} | {p.description} |" for n, p in presets.PRESETS.items()]
    lines += [
        "",
        "## Config fields (`--set FIELD=V`, sweep axes)",
        "",
        "| field | kind | default | default grid |",
        "|---|---|---|---|",
    ]
    default = PPOConfig()
    for field in PPOConfig.traced_fields() + PPOConfig.static_fields():
        kind = "static" if field in PPOConfig.static_fields() else "traced"
        grid = ", ".join(map(str, DEFAULT_GRIDS.get(field, []))) or "–"
        lines.append(f"| `{field}` | {kind} | {runner.format_value(getattr(default, field))} | {grid} |")
    for env in envs.names():
        lines += [
            "",
            f"## Env options of `{env}` (`--set OPTION=V`, sweep axes)",
            "",
            "| option | kind | default |",
            "|---|---|---|",
        ]
        lines += [f"| `{n}` | {k} | {runner.format_value(d)} |" for n, k, d in envs.describe_options(env)]
    return "\n".join(lines) + "\n"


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


def point_label(grid: dict[str, list], i: int, sep: str = ",") -> str:
    """Grid point i as "field=value,field=value" (a run directory's name; sep=", " for prose)."""
    return sep.join(f"{k}={runner.format_value(v[i])}" for k, v in grid.items())


def summarize(grid: dict[str, list], metrics: dict[str, np.ndarray], threshold: float | None = None) -> dict:
    """Final return/success per point (mean/std over seeds, last 10% of updates), steps to
    threshold, the best point, diverged points (with their diverged seeds, from which env
    step, and the finite seeds' return), a one-line takeaway computed from the data, and
    "test": the tests behind the takeaway (see `evidence`), whose text ends the takeaway."""
    ret = metrics["episode_return"]  # [P, S, U]
    P, S, U = ret.shape
    tail = max(1, U // 10)
    final = logs.nanmean(ret[..., -tail:], -1)  # [P, S]
    # diverged: a loss went non-finite (a NaN return alone only means no episode has finished yet)
    finite_loss = np.isfinite(metrics["value_loss"]) & np.isfinite(metrics["policy_loss"])  # [P, S, U]
    bad_seed = ~finite_loss.all(-1)  # [P, S]
    diverged = [p for p in range(P) if bad_seed[p].any()]
    final_mean = np.array([logs.nanmean(final[p]) if p not in diverged else np.nan for p in range(P)])
    success = metrics.get("success")
    final_success = logs.nanmean(success[..., -tail:], -1) if success is not None else None
    best = (
        int(np.nanargmax(np.where(np.isfinite(final_mean), final_mean, -np.inf)))
        if np.isfinite(final_mean).any()
        else 0
    )
    if threshold is None and np.isfinite(final_mean).any():
        lo = logs.nanmean(ret[..., : max(1, U // 20)])
        threshold = (
            float(lo + 0.8 * (np.nanmax(final_mean) - lo)) if np.isfinite(lo) else float(0.8 * np.nanmax(final_mean))
        )
    steps = metrics["env_steps"][0, 0]
    seed_mean = logs.nanmean(ret, 1)  # [P, U]
    to_threshold = []
    for p in range(P):
        hit = np.flatnonzero(seed_mean[p] >= threshold) if threshold is not None else []
        to_threshold.append(float(steps[hit[0]]) if len(hit) else None)
    points = []
    for p in range(P):
        spread = ci95(final[p]) if p not in diverged else {"std": float("nan"), "ci": float("nan"), "n": 0}
        points.append(
            {
                "values": {k: v[p] for k, v in grid.items()},
                "final_return_mean": float(final_mean[p]),
                "final_return_std": spread["std"],  # sample std (ddof 1)
                "final_return_ci95": spread["ci"],  # t-interval half-width
                "n_seeds": spread["n"],
                "final_return_per_seed": [
                    float(v) if not bad_seed[p, s_] else float("nan") for s_, v in enumerate(final[p])
                ],
                "steps_to_threshold_per_seed": [_first_reach(ret[p, s_], steps, threshold) for s_ in range(S)],
                "final_success": float(logs.nanmean(final_success[p]))
                if final_success is not None and p not in diverged
                else None,
                "steps_to_threshold": to_threshold[p],
                "diverged": p in diverged,
            }
        )
        if p in diverged:  # which seeds, from when, and what the others reached
            points[-1].update(
                {
                    "diverged_seeds": [int(i) for i in np.flatnonzero(bad_seed[p])],
                    "diverged_from_env_steps": float(steps[np.flatnonzero(~finite_loss[p].all(0))[0]]),
                    "finite_seeds_return_mean": float(logs.nanmean(final[p][~bad_seed[p]])),
                    "finite_seeds_return_std": ci95(final[p][~bad_seed[p]])["std"],
                }
            )
    text, direction = takeaway(grid, final_mean, best)
    steps_to = np.array([[np.nan if v is None else v for v in pt["steps_to_threshold_per_seed"]] for pt in points])
    tested = np.where(bad_seed | np.isin(np.arange(P), diverged)[:, None], np.nan, final)  # diverged points: out
    test = evidence(grid, tested, steps_to, float(steps[-1]), best)
    return {
        "points": points,
        "best_point": best,
        "threshold": threshold,
        "diverged": diverged,
        "env_steps_total": float(steps[-1]),
        "takeaway": text + test.pop("text"),
        "direction": direction,
        "test": test,
    }


def _first_reach(curve: np.ndarray, steps: np.ndarray, threshold: float | None) -> float | None:
    """Env steps at which one seed's return curve [U] first reaches `threshold` (None: never)."""
    hit = np.flatnonzero(curve >= threshold) if threshold is not None else []
    return float(steps[hit[0]]) if len(hit) else None


def evidence(grid: dict[str, list], final: np.ndarray, steps_to: np.ndarray, budget: float, best: int) -> dict:
    """The tests behind a takeaway, with the verdict rule of report claims (`experiments.claims`,
    Holm over the tests of this sweep): on one numeric axis of 3+ points, the trend of the final
    return over the grid (slope per grid step, seeds as blocks) and of the env steps to the
    threshold (a seed that never reached it counts the whole run); on any grid, the best point
    against the runner-up (paired by seed). final, steps_to [P, S].
    -> {"tests": [named, decided claim records], "text"} (no tests: an empty list and no text)."""
    mean = logs.nanmean(final, 1)
    ranked = [int(p) for p in np.argsort(-np.where(np.isfinite(mean), mean, -np.inf)) if np.isfinite(mean[p])]
    tests = []  # each: (its test, what a verdict says: agrees / disagrees / neither; the claim is the first)
    field = next(iter(grid))
    numeric = len(grid) == 1 and all(_is_number(v) for v in grid[field])
    if numeric and len(ranked) >= 3:
        order = sorted(ranked, key=lambda p: as_number(grid[field][p]))
        x = [as_number(grid[field][p]) for p in order]
        word = WORDS.get(field, field)
        tests.append(
            (
                {
                    **claims.tested("trend", x=x, y=final[order], direction="higher"),
                    "name": "return",
                    "unit": "per grid step",
                },
                (
                    f"the final return rises with {word}",
                    f"the final return falls with {word}",
                    f"no significant trend of the final return in {word}",
                ),
            )
        )
        if np.isfinite(steps_to[order]).any():
            tests.append(
                (
                    {
                        **claims.tested(
                            "trend", x=x, y=-np.nan_to_num(steps_to[order], nan=budget), direction="higher"
                        ),
                        "name": "speed",
                        "unit": "env steps fewer per grid step",
                    },
                    (
                        f"higher {word} reaches the threshold in fewer env steps",
                        f"higher {word} needs more env steps to the threshold",
                        f"no significant trend of the env steps to the threshold in {word}",
                    ),
                )
            )
    if len(ranked) >= 2:
        other, versus = ranked[1], point_label(grid, ranked[1], ", ")
        tests.append(
            (
                {
                    **claims.tested("arms", a=final[best], b=final[other], better="higher"),
                    "name": "best",
                    "versus": other,
                    "unit": "final return",
                    "claim": f"{point_label(grid, best, ', ')} beats the runner-up {versus}",
                },  # names the best
                (
                    f"the best beats the runner-up ({versus})",
                    f"the runner-up ({versus}) beats the best",
                    f"the best is not distinguishable from the runner-up ({versus})",
                ),
            )
        )
    tests = [{"claim": says[0], **t, "says": says} for t, says in tests]
    if not tests:
        return {"tests": [], "text": ""}
    tests = claims.decide(tests)

    def line(t):
        agrees, disagrees, neither = t["says"]
        what = {"agrees": agrees, "disagrees": disagrees}.get(t["verdict"], neither)
        num = claims.num
        return (
            f"{what}: {num(t['effect'])} {t['unit']} (95% CI {num(t['ci'][0])} to {num(t['ci'][1])}, "
            f"n = {t['n']}, p = {num(t['p'])}, Holm {num(t['p_holm'])})"
        )

    return {"tests": tests, "text": f". Tests (Holm over {len(tests)}): " + "; ".join(line(t) for t in tests)}


def _is_number(v: Any) -> bool:
    try:
        as_number(v)
        return not isinstance(v, bool)
    except (TypeError, ValueError):
        return False


def takeaway(grid: dict[str, list], final_mean: np.ndarray, best: int) -> tuple[str, str]:
    """(one-line takeaway, direction) from final returns. Direction: "higher" / "lower" (the best
    point is an end of the grid and |Spearman ρ| ≥ 0.5), "middle" (the best is inside the
    grid), "none" (the best is an end but there is no trend), "best" (several fields)."""
    fields = list(grid)
    ok = np.isfinite(final_mean)
    best_desc = point_label(grid, best, ", ")
    if len(fields) > 1 or ok.sum() < 2:
        return f"best: {best_desc} (final return {final_mean[best]:.3g})", "best"
    field = fields[0]
    word = WORDS.get(field, field)
    vals = np.array([as_number(v) for v in grid[field]], dtype=float)
    order = np.argsort(vals)
    v, r = vals[order][ok[order]], final_mean[order][ok[order]]
    rho = _spearman(v, r)
    lo_txt = f"{r[0]:.3g} at {word}={runner.format_value(v[0])}"
    hi_txt = f"{r[-1]:.3g} at {word}={runner.format_value(v[-1])}"
    at_end = best in (order[ok[order]][0], order[ok[order]][-1])
    if at_end and abs(rho) >= 0.5:
        direction = "higher" if rho > 0 else "lower"
        text = f"{direction} {word} was better: final return {lo_txt} vs {hi_txt} (Spearman ρ = {rho:+.2f}); best {best_desc}"
        return text, direction
    if at_end:
        return (
            f"no clear trend in {word} (Spearman ρ = {rho:+.2f}): best {best_desc} "
            f"(final return {final_mean[best]:.3g}; {lo_txt}, {hi_txt})"
        ), "none"
    return f"a middle {word} was best: {best_desc} (final return {final_mean[best]:.3g}; {lo_txt}, {hi_txt})", "middle"


def as_number(v: Any) -> float:
    if isinstance(v, str):
        return float(SCHEDULES.get(v, v))
    return float(v)


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation, ties averaged; 0 when either side is constant."""
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return 0.0
    return float(scipy_stats.spearmanr(x, y).statistic)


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


if __name__ == "__main__":
    cli.command(main)

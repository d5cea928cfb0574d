"""The co-optimization study: train every setting (its seeds vmapped), evaluate each at
pinned masses, summarise and write the outputs."""

from __future__ import annotations

import os
import time
from typing import Sequence

import jax
import numpy as np

import envs
from experiments import claims as claims_lib
from experiments.co_optimization.analysis import compare, convergence, speedup, training_claims
from experiments.co_optimization.outputs import write_report
from experiments.co_optimization.spec import (
    GPU_SEEDS,
    ROWS,
    SETTINGS,
    SPECS,
    TINY_EVAL_ENVS,
    TINY_SEEDS,
    default_config,
    setting_options,
)
from experiments.common import is_tiny
from experiments.stats import ci95
from ppo_mjx import evaluate, logs, provenance, runner
from ppo_mjx.config import PPOConfig


def _value_index(values: Sequence[float], v: float) -> int:
    return int(np.flatnonzero(np.isclose(values, v))[0])


def run_study(
    env_name: str = "pendulum",
    out: str | None = None,
    seeds: int | Sequence[int] | None = None,
    config: PPOConfig | None = None,
    tiny: bool | None = None,
    env_options: dict | None = None,
    values: Sequence[float] | None = None,
    eval_envs: int | None = None,
    extra: bool = True,
    progress: bool = True,
    max_parallel: int | None = None,
    eval_seed: int = 12345,
    resume: bool = False,
) -> dict:
    """Train the settings, evaluate them at pinned masses, write table.md, generalization.png,
    training_curves.png and results.json into `out`; returns the results dict. `resume`
    continues each setting's run from its checkpoint (a finished one is only loaded), so an
    interrupted study ends as the uninterrupted one would."""
    if env_name not in SPECS:
        raise ValueError(f"co-optimization study supports {sorted(SPECS)}, not {env_name!r}")
    tiny = is_tiny(tiny)
    spec = SPECS[env_name]
    out = out or os.path.join("runs", f"co_optimization-{env_name}")
    if seeds is None:
        seeds = TINY_SEEDS if tiny else GPU_SEEDS
    seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    config = (config or default_config(env_name, tiny)).validate()
    eval_envs = int(eval_envs or (TINY_EVAL_ENVS if tiny else spec["eval_envs"]))
    sweep = [float(v) for v in (values if values is not None else (spec["tiny_sweep"] if tiny else spec["sweep"]))]
    values = sorted({round(v, 6) for v in sweep + [spec["low"], spec["high"]]})
    settings = [k for k in SETTINGS if extra or k != "random_blind"]
    param = spec["param"]
    os.makedirs(out, exist_ok=True)
    print(
        f"[co-opt] {env_name}: {len(settings)} settings x {len(seeds)} seeds (vmapped), "
        f"{config.num_envs} envs x {config.num_updates} updates = {config.num_updates * config.batch_size:,} "
        f"env steps per seed; evaluation at {len(values)} {param} values x {eval_envs} envs"
    )

    results = train_settings(env_name, settings, config, seeds, env_options, out, resume, progress, max_parallel)
    per_seed, eval_wall = evaluate_settings(
        env_name, settings, results, config, values, eval_envs, env_options, eval_seed
    )
    summary, curves = summarize(
        env_name, settings, results, per_seed, eval_wall, values, config, seeds, eval_envs, tiny, out, extra, eval_seed
    )
    write_report(summary, curves, results, out)
    return summary


def train_settings(
    env_name: str,
    settings: Sequence[str],
    config: PPOConfig,
    seeds: list[int],
    env_options: dict | None,
    out: str,
    resume: bool = False,
    progress: bool = True,
    max_parallel: int | None = None,
) -> dict[str, runner.Result]:
    """Each setting's seeds as one vmapped run in out/<setting>/ (resumed or only loaded with `resume`)."""
    results: dict[str, runner.Result] = {}
    for key in settings:
        opts = setting_options(env_name, key, env_options)
        exp = runner.Experiment(
            env=env_name, configs=[config], seeds=seeds, env_options=opts, name=f"{env_name} {SETTINGS[key][0]} {key}"
        )
        results[key] = runner.resume_or_run(
            exp, os.path.join(out, key), resume, progress=progress, max_parallel=max_parallel
        )
        sps = results[key].metrics["steps_per_s"][0, 0]
        print(
            f"[co-opt] trained {SETTINGS[key][0]} {key} in {results[key].wall_s:.1f} s "
            f"({np.median(sps[1:] if sps.size > 1 else sps):,.0f} env steps/s after the first chunk)",
            flush=True,
        )
    return results


def evaluate_settings(
    env_name: str,
    settings: Sequence[str],
    results: dict[str, runner.Result],
    config: PPOConfig,
    values: list[float],
    eval_envs: int,
    env_options: dict | None,
    eval_seed: int,
):
    """Every seed's policy of every setting at every pinned mass (one program per setting) ->
    ({setting: {metric: [S, V] per-seed means over the envs}}, {setting: evaluation seconds})."""
    spec = SPECS[env_name]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    eval_envs_by_observe: dict[bool, envs.MjxTask] = {}
    per_seed: dict[str, dict[str, np.ndarray]] = {}
    eval_wall = {}
    for key in settings:
        observe = SETTINGS[key][3]
        if observe not in eval_envs_by_observe:  # one env object per obs layout: one compile each
            eval_envs_by_observe[observe] = envs.make(env_name, observe_params=observe, **(env_options or {}))
        env = eval_envs_by_observe[observe]
        batch = evaluate.stack_policies(results[key])
        t0 = time.time()
        stats = evaluate.evaluate_at_params_jit(
            env,
            config,
            batch.params,
            batch.obs_stats,
            {spec["param"]: np.asarray(values, np.float32)},
            jax.random.PRNGKey(eval_seed),
            eval_envs,
            None,
        )
        stats = jax.device_get(stats)
        eval_wall[key] = time.time() - t0
        print(f"[co-opt] evaluated {key} in {eval_wall[key]:.1f} s", flush=True)
        per_seed[key] = {m: logs.nanmean(np.asarray(stats[m]), -1) for m in metric_keys + ["length"]}  # [S, V]
    return per_seed, eval_wall


def summarize(
    env_name: str,
    settings: Sequence[str],
    results: dict[str, runner.Result],
    per_seed: dict,
    eval_wall: dict,
    values: list[float],
    config: PPOConfig,
    seeds: list[int],
    eval_envs: int,
    tiny: bool,
    out: str,
    extra: bool,
    eval_seed: int,
) -> tuple[dict, dict]:
    """(The study's results: the report's table rows, every claim tested and decided, Holm over
    all of them, convergence and the per-seed evaluation; the generalization curves
    {setting: {metric: [ci95 per value]}})."""
    spec = SPECS[env_name]
    param, unit = spec["param"], spec["unit"]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    curves = {
        key: {m: [ci95(per_seed[key][m][:, v]) for v in range(len(values))] for m in metric_keys} for key in settings
    }

    def cell(key: str, which: str, metric: str) -> dict:
        v = _value_index(values, spec[which])
        col = per_seed[key][metric][:, v]
        return {**ci95(col), "per_seed": [float(x) for x in col]}

    rows = []
    for key, which in ROWS:
        if key not in settings:
            continue
        rows.append(
            {
                "setting": key,
                "policy": SETTINGS[key][0],
                "description": SETTINGS[key][1],
                "at": which,
                "value": spec[which],
                "metrics": {m: cell(key, which, m) for m in metric_keys},
                "report": spec["report"].get((key, which)),
            }
        )

    claims = [
        (
            "A",
            "the fixed-mass policy (2) is best on the mass it was trained on: (2) beats (1) at the low mass",
            ("fixed", "low"),
            ("co_opt", "low"),
        ),
        ("B", "co-optimization generalises: (1) beats (2) at the high mass", ("co_opt", "high"), ("fixed", "high")),
    ]
    if extra:
        claims.append(
            (
                "extra",
                "it is the mass input, not randomisation: (1) beats (5) at the high mass",
                ("co_opt", "high"),
                ("random_blind", "high"),
            )
        )
    verdicts = []
    for name, claim, a, b in claims:
        per_metric = {m: compare(cell(*a, m), cell(*b, m), better) for m, _, better in spec["metrics"]}
        verdicts.append({"name": name, "claim": claim, "a": list(a), "b": list(b), "metrics": per_metric})
    conv = {key: convergence(results[key]) for key in settings}
    curve_claims = training_claims(results, conv)
    decided = iter(claims_lib.decide([v["metrics"][m] for v in verdicts for m in v["metrics"]] + curve_claims))  # Holm
    for v in verdicts:
        v["metrics"] = {m: {**next(decided), "ci_overlap": c["ci_overlap"]} for m, c in v["metrics"].items()}
    curve_claims = [{**c, **next(decided)} for c in curve_claims]

    summary = {
        "env": env_name,
        "param": param,
        "unit": unit,
        "train_range": list(spec["train_range"]),
        "low": spec["low"],
        "high": spec["high"],
        "values": values,
        "seeds": seeds,
        "eval_envs": eval_envs,
        "tiny": tiny,
        "config": config.to_dict(),
        "env_steps_per_seed": config.num_updates * config.batch_size,
        "settings": {
            key: {
                "policy": SETTINGS[key][0],
                "description": SETTINGS[key][1],
                "env_options": results[key].experiment.env_options,
                "run_dir": os.path.join(out, key),
                "train_wall_s": float(results[key].wall_s),
                "eval_wall_s": float(eval_wall[key]),
                "split": results[key].split,
                "convergence": conv[key],
            }
            for key in settings
        },
        "evaluation": {
            key: {
                **{
                    m: {
                        "mean": [c["mean"] for c in curves[key][m]],
                        "ci": [c["ci"] for c in curves[key][m]],
                        "per_seed": np.asarray(per_seed[key][m]).tolist(),
                    }
                    for m in metric_keys
                },
                "length": {"per_seed": np.asarray(per_seed[key]["length"]).tolist()},
            }
            for key in settings
        },
        "eval_seed": eval_seed,
        "provenance": provenance.collect(),
        "table": rows,
        "verdicts": verdicts,
        "training_claims": curve_claims,
        "speedup": speedup(conv),
    }
    return summary, curves

"""The race against Brax's PPO (`python -m experiments.bench --sections race`): ours and
Brax's trained on one env in one process, each side's time to a return threshold (startup
included and excluded), final return and env steps/s after compile.

Startup is what a side spends before its first update runs at speed: ours, building the
learner, its initial state and compiling its update program (timed, ahead of time); Brax,
its time to its first progress report (setup, the evaluator's compile and the evaluation
before training) plus its training epoch's compile, estimated as the first epoch's time less
that epoch's steps at Brax's own later speed. `race_with_caches` runs the race in fresh
processes sharing one JAX persistent compilation cache, first empty (cold), then filled
(warm): both sides get the same cache, so the warm race is what a rerun costs either user."""

from __future__ import annotations

import json
import tempfile
import time

import jax
import numpy as np

import envs
from experiments.bench import bench_config
from ppo_mjx import cli
from ppo_mjx.train import make_learner

# the race's env options when --race-set is not given: the pendulum at 0.5 kg must pump energy
RACE_OPTIONS = {"pendulum": ["mass=0.5"]}
# the race's return threshold when --race-threshold is not given; other envs race to the common return
RACE_THRESHOLDS = {"pendulum": 25.0, "biped": 40.0}
# the race's (num_envs, env steps per side) when --race-num-envs / --race-steps are not given;
# lift learned nothing in 4M steps at 4,096 envs, and learns far more per step at 1,024
# (docs/benchmarks.md)
RACE_SIZES = {
    "pendulum": (2048, 5_000_000),
    "biped": (4096, 20_000_000),
    "franka_reach": (4096, 6_000_000),
    "franka_lift": (1024, 10_000_000),
}


def race_options(env_name: str, pairs: list[str] | None) -> dict:
    """--race-set KEY=VALUE pairs (or the env's RACE_OPTIONS when none are given) -> env
    options, checked like --set (`cli.split_overrides`); config fields are refused, since the
    race runs the Brax-matched config."""
    pairs = RACE_OPTIONS.get(env_name, []) if pairs is None else pairs
    config, options = cli.split_overrides(pairs, env_name)
    if config:
        raise ValueError(f"--race-set takes env options of {env_name!r}, not config fields: {sorted(config)}")
    return options


def race_threshold(env_name: str, text: str | None) -> float | None:
    """--race-threshold (a return, or "common") -> the threshold, None meaning the common return
    (see `common_return`); not given: the env's RACE_THRESHOLDS entry, else the common return."""
    if text is None:
        return RACE_THRESHOLDS.get(env_name)
    if text == "common":
        return None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--race-threshold: {text!r} is neither a number nor 'common'") from None


def common_return(*returns: list[float]) -> float:
    """The highest return every side reached: min over the sides of each side's best finite
    return. Racing to it needs no threshold chosen in advance, and both sides reach it."""
    best = [max((r for r in rs if np.isfinite(r)), default=-np.inf) for rs in returns]
    return float(min(best))


def brax_steps_per_s(train_sps: list[float]) -> float:
    """Brax's env steps/s after compile: the median of its per-epoch training/sps after the
    first epoch, whose time includes the compile (nan with one epoch)."""
    return float(np.median(train_sps[1:])) if len(train_sps) > 1 else float("nan")


def chunk_steps_per_s(steps: list[int], times: list[float]) -> float:
    """Env steps/s after compile from cumulative (steps, seconds) at the end of each chunk of a
    run: the median rate of the chunks after the first, whose time includes the compile."""
    rates = np.diff(steps) / np.diff(times)
    return float(np.median(rates)) if len(rates) else float("nan")


def brax_times_without_evals(times: list[float], steps: list[int], train_sps: list[float]) -> list[float]:
    """Brax's seconds at each evaluation with its evaluation passes after the first taken
    out: the first evaluation's time (setup, and the evaluation before training) plus the
    training time of each epoch since, (steps[k+1] - steps[k]) / train_sps[k]. The training
    compile stays in (it is in the first epoch's time); the evaluator's second compile, which
    falls between epochs, is taken out with the evaluations."""
    epochs = np.diff(steps)[: len(train_sps)] / np.asarray(train_sps[: len(steps) - 1])
    return [float(t) for t in times[0] + np.concatenate([[0.0], np.cumsum(epochs)])]


def brax_startup_s(times: list[float], steps: list[int], train_sps: list[float]) -> float:
    """Brax's startup (see the module's doc): its first report's time plus the training compile
    in its first epoch, (steps[1] - steps[0]) * (1 / train_sps[0] - 1 / later speed); nan with
    fewer than two epochs."""
    if len(train_sps) < 2 or len(steps) < 2:
        return float("nan")
    epoch = steps[1] - steps[0]
    return float(times[0] + max(epoch / train_sps[0] - epoch / brax_steps_per_s(train_sps), 0.0))


def after(t: float | None, startup: float) -> float | None:
    """A time to the threshold with the startup taken out (None: never reached; 0 when reached
    before training ran, by the untrained policy's first evaluation)."""
    return None if t is None or not np.isfinite(startup) else float(max(t - startup, 0.0))


def brax_race(
    env_name: str, num_envs: int, total_steps: int, threshold: float | None, quick: bool, env_options: dict, evals: int
) -> dict:
    """Ours and Brax's PPO trained to `total_steps` on the same env under the Brax-matched
    config: wall-clock (compile included) to a return threshold (None: the common return),
    the final return, and each side's env steps/s after compile (`chunk_steps_per_s`,
    `brax_steps_per_s`), so one run of each side gives both the race and the speed ratio.
    Both sides report about `evals` times, so the time to the threshold is known to within
    about total_steps / evals env steps."""
    from experiments.bench.brax_baseline import brax_train

    cfg = bench_config(env_name, num_envs, quick, brax_matched=True).replace(total_steps=total_steps)
    env = envs.make(env_name, **env_options)

    def report(who):  # a line per evaluation, so a run stopped by a time limit shows how far it got
        return lambda step, t, ret: print(
            f"[race] {env_name} {who}: {step:,} steps at {t:.1f} s, return {ret:.4g}", flush=True
        )

    brax = brax_train(env, cfg, total_steps, num_evals=evals, eval_envs=8 if quick else 128, report=report("brax"))
    ours_report = report("ours")
    t0 = time.time()
    times, rets, steps = [], [], []
    # Equal chunks, at least num_updates in all: a shorter last chunk would compile again
    # (the chunk length is static), as Brax too rounds its epochs up.
    chunk = -(-cfg.num_updates // evals)

    # Our run with the host loop in chunks, timing each (startup included, as Brax's is).
    learner = make_learner(env, cfg)
    state = jax.jit(learner.init)(cfg, jax.random.PRNGKey(0))
    run = jax.jit(learner.updates, static_argnums=2).lower(cfg, state, chunk).compile()
    startup = time.time() - t0
    for done in range(chunk, cfg.num_updates + chunk, chunk):
        state, m = run(cfg, state)
        m = jax.device_get(m)
        times.append(time.time() - t0)
        rets.append(float(m["episode_return"][-1]))
        steps.append(done * cfg.batch_size)
        ours_report(steps[-1], times[-1], rets[-1])
    ours_wall = time.time() - t0

    rule = "given"
    if threshold is None:
        threshold, rule = common_return(rets, brax["returns"]), "common: the highest return both sides reached"

    def first_time(ts, rs):
        hit = [t for t, r in zip(ts, rs) if np.isfinite(r) and r >= threshold]
        return hit[0] if hit else None

    ours_sps, brax_sps = chunk_steps_per_s(steps, times), brax_steps_per_s(brax["train_sps"])
    ours_time = first_time(times, rets)
    brax_without_evals = first_time(
        brax_times_without_evals(brax["times"], brax["steps"], brax["train_sps"]), brax["returns"]
    )
    brax_startup = brax_startup_s(brax["times"], brax["steps"], brax["train_sps"])
    return {
        "env": env_name,
        "env_options": env_options,
        "num_envs": num_envs,
        "total_steps": total_steps,
        "threshold": threshold,
        "threshold_rule": rule,
        "speedup": ours_sps / brax_sps,
        "ours": {
            "wall_s": ours_wall,
            "final_return": rets[-1],
            "time_to_threshold_s": ours_time,
            "startup_s": startup,
            "time_to_threshold_after_startup_s": after(ours_time, startup),
            "steps_per_s": ours_sps,
            "curve": list(zip(steps, times, rets)),
        },
        "brax": {
            "wall_s": brax["wall_s"],
            "final_return": brax["returns"][-1],
            "time_to_threshold_s": first_time(brax["times"], brax["returns"]),
            "time_to_threshold_without_evals_s": brax_without_evals,
            "startup_s": brax_startup,  # estimated (see brax_startup_s)
            "time_to_threshold_after_startup_s": after(brax_without_evals, brax_startup),
            "steps_per_s": brax_sps,
            "epoch_steps_per_s": brax["train_sps"],  # Brax's own training/sps, evaluation excluded
            "curve": list(zip(brax["steps"], brax["times"], brax["returns"])),
        },
        "note": "ours: mean return of training episodes; Brax: its eval/episode_reward (stochastic eval)",
    }


_RACE_PROBE = """
import json, sys
from ppo_mjx import compile_cache
compile_cache.enable(sys.argv[1])
from experiments.bench.race import brax_race
print("RESULT", json.dumps(brax_race(**json.loads(sys.argv[2]))))
"""
CACHES = ("cold", "warm")


def race_with_caches(
    env_name: str, num_envs: int, total_steps: int, threshold: float | None, quick: bool, env_options: dict, evals: int
) -> dict:
    """`brax_race` in a fresh process on an empty JAX compilation cache, then in another on
    the same, filled cache: the cold race's row, with the warm race's under "warm" (raced to
    the cold race's threshold, so both race to one return)."""
    from experiments.bench.compile import run_probe

    args = dict(
        env_name=env_name,
        num_envs=num_envs,
        total_steps=total_steps,
        threshold=threshold,
        quick=quick,
        env_options=env_options,
        evals=evals,
    )
    with tempfile.TemporaryDirectory() as cache:
        cold = run_probe(_RACE_PROBE, cache, json.dumps(args))
        warm = run_probe(_RACE_PROBE, cache, json.dumps({**args, "threshold": cold["threshold"]}))
    keep = (
        "wall_s",
        "final_return",
        "time_to_threshold_s",
        "time_to_threshold_without_evals_s",
        "startup_s",
        "time_to_threshold_after_startup_s",
    )
    return {
        **cold,
        "cache": "cold",
        "warm": {
            "threshold": warm["threshold"],
            **{side: {k: warm[side][k] for k in keep if k in warm[side]} for side in ("ours", "brax")},
        },
    }

"""`python -m experiments.bench`: side-by-side speed measurements on the current device.

Sections (all timings after compile, medians over repeats, one process, one device):
  raw      env steps/s of the batched env alone (random actions, jitted lax.scan)
  fused    env steps/s of our whole training program, its compile time, ratio fused/raw,
           and a time breakdown by ablation: physics | + policy forward (rollout) | + update
  brax     Brax's ppo.train on the same env with matched hyperparameters: steps/s, and
           wall-clock to a return threshold for ours and Brax's
  sweep    one vmapped 8-value x 4-seed grid vs the same 32 configs run one after another
  scaling  training steps/s and program memory as num_envs doubles

Writes docs/benchmarks.json and docs/benchmarks.md (GPU name, JAX/MJX versions, date).
`--quick` is a tiny CPU smoke run (CI): it checks the script and its files, not speed.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.bench import device_info
from ppo_mjx import presets, rollout, runner
from ppo_mjx.config import PPOConfig
from ppo_mjx.train import make_learner

ENV_PRESETS = {"pendulum": "pendulum_gpu", "biped": "biped_gpu", "franka_reach": "reach_skrl", "franka_lift": "lift_skrl"}


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _config(env_name: str, num_envs: int, quick: bool) -> PPOConfig:
    cfg = presets.get(ENV_PRESETS[env_name]).build_config(num_envs=num_envs)
    if quick:
        cfg = cfg.replace(rollout_length=8, num_minibatches=2, num_epochs=1, policy_hidden=(16,), value_hidden=(16,))
    return cfg


def raw_physics(env_name: str, num_envs: int, steps: int, repeats: int) -> dict:
    env = envs.wrap(envs.make(env_name), num_envs)
    act = env.action_size

    @jax.jit
    def run(state, key):
        def body(s, k):
            return env.step(s, jax.random.uniform(k, (num_envs, act), minval=-1, maxval=1)), None

        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    t = time.perf_counter()
    state = jax.block_until_ready(run(state, jax.random.PRNGKey(1)))
    compile_s = time.perf_counter() - t
    sec = _median_time(lambda: run(state, jax.random.PRNGKey(2)), repeats)
    return {"env": env_name, "num_envs": num_envs, "steps_per_s": num_envs * steps / sec, "compile_s": compile_s}


def fused_training(env_name: str, num_envs: int, updates: int, repeats: int, quick: bool, breakdown: bool,
                   raw_steps_per_s: float | None = None) -> dict:
    """Our full training program; optionally time physics / rollout / full update by ablation
    (physics from `raw_steps_per_s` of the same env and num_envs when given)."""
    env = envs.make(env_name)
    cfg = _config(env_name, num_envs, quick)
    learner = make_learner(env, cfg)
    state = jax.jit(learner.init)(cfg, jax.random.PRNGKey(0))
    run = jax.jit(learner.updates, static_argnums=2)
    t = time.perf_counter()
    compiled = run.lower(cfg, state, updates).compile()
    compile_s = time.perf_counter() - t
    mem = compiled.memory_analysis()
    state, _ = jax.block_until_ready(compiled(cfg, state))
    sec = _median_time(lambda: compiled(cfg, state)[1], repeats)
    out = {
        "env": env_name, "preset": ENV_PRESETS[env_name], "num_envs": num_envs,
        "steps_per_s": updates * cfg.batch_size / sec, "compile_s": compile_s,
        "program_bytes": int(mem.temp_size_in_bytes + mem.argument_size_in_bytes + mem.output_size_in_bytes) if mem else None,
    }
    if breakdown:
        @jax.jit
        def rollout_only(s, key):
            return rollout.rollout(learner.env, learner.policy, learner.value, cfg, s.params, s.obs_stats,
                                   s.value_stats, s.env_state, key)[0]

        jax.block_until_ready(rollout_only(state, jax.random.PRNGKey(3)))
        t_roll = _median_time(lambda: rollout_only(state, jax.random.PRNGKey(3)), repeats)
        phys = raw_steps_per_s or raw_physics(env_name, num_envs, cfg.rollout_length, repeats)["steps_per_s"]
        t_phys = cfg.batch_size / phys
        t_update = sec / updates
        out["breakdown_s_per_update"] = {
            "physics": t_phys,
            "policy_forward_and_sampling": max(t_roll - t_phys, 0.0),
            "gae_and_sgd": max(t_update - t_roll, 0.0),
            "total": t_update,
        }
    return out


def brax_comparison(env_name: str, num_envs: int, total_steps: int, threshold: float | None, quick: bool,
                    env_options: dict) -> dict:
    from experiments.bench.brax_baseline import brax_train

    cfg = _config(env_name, num_envs, quick).replace(total_steps=total_steps)
    # Brax's PPO has no value scaler, value clipping or KL-adaptive schedule: match it.
    cfg = cfg.replace(normalize_value=False, value_clip=0.0, lr_schedule=0)
    env = envs.make(env_name, **env_options)
    evals = 3 if quick else 10
    brax = brax_train(env, cfg, total_steps, num_evals=evals, eval_envs=8 if quick else 128)
    t0 = time.time()
    times, rets, steps = [], [], []
    chunk = max(1, cfg.num_updates // evals)

    # Our run with the host loop in chunks, timing each (includes compile, as Brax's does).
    learner = make_learner(env, cfg)
    state = jax.jit(learner.init)(cfg, jax.random.PRNGKey(0))
    run = jax.jit(learner.updates, static_argnums=2)
    done = 0
    while done < cfg.num_updates:
        n = min(chunk, cfg.num_updates - done)
        state, m = run(cfg, state, n)
        m = jax.device_get(m)
        done += n
        times.append(time.time() - t0)
        rets.append(float(m["episode_return"][-1]))
        steps.append(done * cfg.batch_size)
    ours_wall = time.time() - t0
    sec = _median_time(lambda: run(cfg, state, chunk)[1], 2)
    ours_sps = chunk * cfg.batch_size / sec
    # Brax's own training/sps per epoch; its first epoch includes compilation.
    sps = brax["train_sps"][1:] or brax["train_sps"]
    brax_sps = statistics.median(sps) if sps else float("nan")

    def first_time(ts, rs):
        if threshold is None:
            return None
        hit = [t for t, r in zip(ts, rs) if np.isfinite(r) and r >= threshold]
        return hit[0] if hit else None

    return {
        "env": env_name, "env_options": env_options, "num_envs": num_envs, "total_steps": total_steps,
        "threshold": threshold,
        "ours": {"steps_per_s": ours_sps, "wall_s": ours_wall, "final_return": rets[-1],
                 "time_to_threshold_s": first_time(times, rets), "curve": list(zip(steps, times, rets))},
        "brax": {"steps_per_s": brax_sps, "wall_s": brax["wall_s"], "final_return": brax["returns"][-1],
                 "time_to_threshold_s": first_time(brax["times"], brax["returns"]),
                 "curve": list(zip(brax["steps"], brax["times"], brax["returns"]))},
        "speedup": ours_sps / brax_sps if brax_sps else None,
        "note": "ours: mean return of training episodes; Brax: its eval/episode_reward (stochastic eval)",
    }


def sweep_scaling(env_name: str, points: int, seeds: int, num_envs: int, updates: int, repeats: int, quick: bool) -> dict:
    env = envs.make(env_name)
    base = _config(env_name, num_envs, quick)
    configs = [base.replace(learning_rate=float(lr)) for lr in np.geomspace(1e-4, 3e-3, points)]
    learner = make_learner(env, base)
    flat = [c for c in configs for _ in range(seeds)]
    keys = jnp.stack([jax.random.PRNGKey(s) for _ in configs for s in range(seeds)])
    cfg_b = runner.stack_configs(flat)
    init_b = jax.jit(jax.vmap(learner.init))
    run_b = jax.jit(jax.vmap(learner.updates, in_axes=(0, 0, None)), static_argnums=2)
    state_b = init_b(cfg_b, keys)
    t = time.perf_counter()
    run_b_c = run_b.lower(cfg_b, state_b, updates).compile()
    compile_grid = time.perf_counter() - t
    jax.block_until_ready(run_b_c(cfg_b, state_b))
    grid_s = _median_time(lambda: run_b_c(cfg_b, state_b)[1], repeats)

    run_1 = jax.jit(learner.updates, static_argnums=2)
    init_1 = jax.jit(learner.init)
    states = [init_1(c, keys[i]) for i, c in enumerate(flat)]
    t = time.perf_counter()
    run_1_c = run_1.lower(flat[0], states[0], updates).compile()
    compile_one = time.perf_counter() - t
    jax.block_until_ready(run_1_c(flat[0], states[0]))

    def sequential():
        out = None
        for c, s in zip(flat, states):
            out = run_1_c(c, s)[1]
            jax.block_until_ready(out)
        return out

    seq_s = _median_time(sequential, max(1, repeats - 1))
    return {
        "env": env_name, "grid": f"{points} values x {seeds} seeds", "num_envs_per_config": num_envs,
        "updates": updates, "grid_s": grid_s, "sequential_s": seq_s, "speedup": seq_s / grid_s,
        "compile_grid_s": compile_grid, "compile_one_s": compile_one,
        "speedup_incl_compile_per_separate_run": (seq_s + len(flat) * compile_one) / (grid_s + compile_grid),
    }


def scaling_curve(env_name: str, start: int, max_envs: int, updates: int, repeats: int, quick: bool) -> list[dict]:
    rows, n = [], start
    while n <= max_envs:
        try:
            r = fused_training(env_name, n, updates, repeats, quick, breakdown=False)
        except Exception as e:  # noqa: BLE001 - the largest size that fits is the answer
            if "RESOURCE_EXHAUSTED" in str(e) or "out of memory" in str(e).lower():
                rows.append({"num_envs": n, "error": "out of memory"})
                break
            raise
        if jax.devices()[0].platform == "gpu":
            r["peak_bytes_in_use"] = jax.devices()[0].memory_stats().get("peak_bytes_in_use")
        rows.append(r)
        n *= 2
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--sections", default="raw,fused,brax,sweep,scaling")
    p.add_argument("--envs", default="pendulum,biped,franka_reach,franka_lift")
    p.add_argument("--num-envs", default="1024,4096,16384")
    p.add_argument("--fused-num-envs", default="4096", help="env counts for the fused-training section")
    p.add_argument("--steps", type=int, default=100, help="raw-physics scan length")
    p.add_argument("--updates", type=int, default=5, help="updates per timed fused call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--brax-env", default="pendulum")
    p.add_argument("--brax-set", action="append", default=["mass=0.5"], help="env option for the Brax comparison")
    p.add_argument("--brax-steps", type=int, default=20_000_000)
    p.add_argument("--brax-num-envs", type=int, default=2048)
    p.add_argument("--brax-threshold", type=float, default=25.0)
    p.add_argument("--sweep-env", default="pendulum")
    p.add_argument("--sweep-updates", type=int, default=10)
    p.add_argument("--scaling-env", default="franka_reach")
    p.add_argument("--scaling-max", type=int, default=65536)
    p.add_argument("--quick", action="store_true", help="tiny CPU smoke run")
    p.add_argument("--out", default="docs")
    args = p.parse_args(argv)
    from ppo_mjx.cli import parse_value

    sections = args.sections.split(",")
    env_names = args.envs.split(",")
    counts = [int(n) for n in args.num_envs.split(",")]
    fused_counts = [int(n) for n in args.fused_num_envs.split(",")]
    if args.quick:
        counts, fused_counts = [16], [16]
        args.steps, args.updates, args.repeats = 8, 1, 1
        args.brax_steps, args.brax_num_envs, args.sweep_updates, args.scaling_max = 16 * 8 * 4, 16, 1, 32
    results = {"info": device_info(), "args": vars(args)}
    t_all = time.time()
    os.makedirs(args.out, exist_ok=True)
    name = "benchmarks_quick" if args.quick else "benchmarks"

    def save():  # after every section, so a run cut short keeps what it measured
        from experiments.bench.report import markdown

        results["total_s"] = time.time() - t_all
        with open(os.path.join(args.out, f"{name}.json"), "w") as f:
            json.dump(results, f, indent=1)
        md_path = os.path.join(args.out, f"{name}.md")
        previous = open(md_path).read() if os.path.exists(md_path) else ""
        with open(md_path, "w") as f:
            f.write(markdown(results, previous))

    if "raw" in sections:
        results["raw"] = []
        for e in env_names:
            for n in counts:
                results["raw"].append(raw_physics(e, n, args.steps, args.repeats))
                print("[bench] raw", json.dumps(results["raw"][-1]))
                save()
    if "fused" in sections:
        raw = {(r["env"], r["num_envs"]): r["steps_per_s"] for r in results.get("raw", [])}
        results["fused"] = []
        for e in env_names:
            for n in fused_counts:
                r = fused_training(e, n, args.updates, args.repeats, args.quick, breakdown=(n == fused_counts[0]),
                                   raw_steps_per_s=raw.get((e, n)))
                r["ratio_to_raw"] = r["steps_per_s"] / raw[(e, n)] if (e, n) in raw else None
                results["fused"].append(r)
                print("[bench] fused", json.dumps(r))
                save()
    if "brax" in sections:
        opts = dict(pair.split("=", 1) for pair in args.brax_set)
        results["brax"] = brax_comparison(args.brax_env, args.brax_num_envs, args.brax_steps, args.brax_threshold,
                                          args.quick, {k: parse_value(v) for k, v in opts.items()})
        print("[bench] brax", json.dumps({k: v for k, v in results["brax"].items() if k not in ("ours", "brax")}))
        save()
    if "sweep" in sections:
        results["sweep"] = sweep_scaling(args.sweep_env, 2 if args.quick else 8, 2 if args.quick else 4,
                                         16 if args.quick else 512, args.sweep_updates, args.repeats, args.quick)
        print("[bench] sweep", json.dumps(results["sweep"]))
        save()
    if "scaling" in sections:
        results["scaling"] = scaling_curve(env_names[0] if args.quick else args.scaling_env, 16 if args.quick else 256,
                                           args.scaling_max,
                                           args.updates, args.repeats, args.quick)
        print("[bench] scaling", json.dumps(results["scaling"]))
    save()
    print(f"[bench] wrote {args.out}/{name}.json and {name}.md in {results['total_s']:.0f} s")


if __name__ == "__main__":
    main()

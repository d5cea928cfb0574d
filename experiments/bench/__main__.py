"""`python -m experiments.bench`: side-by-side speed measurements on the current device.

Sections (all timings after compile, medians over repeats, one process, one device):
  raw      env steps/s of the batched env alone (random actions, jitted lax.scan; the reset
           pool refreshed once per rollout, as in training)
  resets   the reset pool against a fresh reset at every step (`reset_pool=false`), side by
           side: raw and fused env steps/s and fused/raw of each, and the task's own vmapped
           step without the wrapper (the physics floor)
  fused    env steps/s of our whole training program, its compile time, ratio fused/raw,
           and a time breakdown by ablation: physics | + policy forward (rollout) | + update
  scaling  training steps/s and program memory as num_envs doubles
  profile  a jax.profiler trace of one fused call: device time by named scope
           (physics / policy / update / other; experiments/bench/profile.py)
  brax     Brax's ppo.train on each env against our program, both under the Brax-matched
           config: env steps/s after compile
  race     ours and Brax's trained on each env, one after another (experiments/bench/race.py):
           wall-clock to a return threshold with startup included and excluded, the final
           return, and both sides' env steps/s after compile; raced in fresh processes on an
           empty (cold), then filled (warm) JAX cache that both sides share
  sweep    one vmapped 8-value x 4-seed grid vs the same 32 configs run one after another
  compile  per env's preset, in fresh processes: XLA compile seconds and wall-clock to the
           first update, with an empty persistent cache (cold) and with it filled (warm)

The programs of a section are lowered one by one, then compiled in parallel threads
(`--workers`), then run one at a time; their compile times overlap accordingly.
Writes docs/benchmarks.json and docs/benchmarks.md (GPU name, JAX/MJX versions, date);
`--merge` keeps what an earlier run in --out measured and this one does not: whole
sections, and the rows (env, num_envs) of the table sections; kept rows and sections are
stamped with their own device and date. `--quick` is a tiny CPU smoke run (CI): it checks the script and
its files, not speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.bench import ENV_PRESETS, bench_config, device_info
from experiments.bench.race import (
    RACE_OPTIONS,
    RACE_SIZES,
    RACE_THRESHOLDS,
    brax_race,
    race_with_caches,
    brax_steps_per_s,
    race_options,
    race_threshold,
)
from ppo_mjx import cli, presets, rollout, runner
from ppo_mjx.config import PPOConfig
from ppo_mjx.train import make_learner

SECTIONS = ("raw", "fused", "resets", "scaling", "profile", "brax", "race", "sweep", "compile")


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return statistics.median(times)


@dataclasses.dataclass
class Program:
    """A lowered XLA program and a builder of its arguments. `compile_all` fills `compiled`
    and `compile_s`; the arguments are built only when the program runs, so programs
    waiting their turn hold no device memory."""

    lowered: Any
    make_args: Callable[[], tuple]
    compiled: Any = None
    compile_s: float = float("nan")
    compile_error: Exception | None = None
    compiler_options: dict | None = None  # XLA debug options for this program alone

    def executable(self):
        """The compiled program; re-raises its compile error (e.g. out of memory)."""
        if self.compiled is None:
            raise self.compile_error or RuntimeError("not compiled")
        return self.compiled


def compile_all(programs: list[Program], workers: int) -> None:
    """Compile `programs` in `workers` threads (XLA releases the GIL while it compiles).
    Each compile_s is then the wall time of that compile while up to `workers` ran at once."""

    def one(p: Program) -> None:
        t = time.perf_counter()
        try:
            p.compiled = p.lowered.compile(compiler_options=p.compiler_options)
        except Exception as e:  # noqa: BLE001 - kept, and raised when the program is run
            p.compile_error = e
        p.compile_s = time.perf_counter() - t

    with ThreadPoolExecutor(max(1, workers)) as pool:
        list(pool.map(one, programs))


def merge_rows(kept: list[dict], rows: list[dict]) -> list[dict]:
    """A table section's rows under --merge: the earlier run's rows (stamped "measured") whose
    (env, num_envs) this run has not measured, then this run's rows. `rows` may already hold
    kept rows from a previous save of this run; only its unstamped rows count as this run's."""
    fresh = [r for r in rows if "measured" not in r]
    new = {(r["env"], r["num_envs"]) for r in fresh}
    return [r for r in kept if (r["env"], r["num_envs"]) not in new] + fresh


def raw_program(env_name: str, num_envs: int, steps: int, rollout_length: int, mode: str = "pool") -> Program:
    """`steps` random-action steps (a multiple of `rollout_length`) in one jitted lax.scan of
    the batched env as trained (mode "pool": the reset pool refreshed every `rollout_length`
    steps; "per_step": a fresh reset at every step) or of the task's own vmapped step
    ("task": no wrapper, no time limit, no resets)."""
    task = envs.make(env_name)
    if mode == "task":
        reset = jax.vmap(task.reset)
        init = lambda key: reset(jax.random.split(key, num_envs))
        step, refresh, act = jax.vmap(task.step), lambda s: s, task.action_size
    else:
        env = envs.wrap(task, num_envs, reset_pool=mode == "pool")
        init, step, refresh, act = env.reset, env.step, env.refresh_pool, env.action_size

    def run(state, key):
        def body(s, k):
            return step(s, jax.random.uniform(k, (num_envs, act), minval=-1, maxval=1)), None

        def rollout(s, k):
            return jax.lax.scan(body, refresh(s), jax.random.split(k, rollout_length))[0], None

        return jax.lax.scan(rollout, state, jax.random.split(key, steps // rollout_length))[0]

    lowered = jax.jit(run).lower(jax.eval_shape(init, jax.random.PRNGKey(0)), jax.random.PRNGKey(1))
    return Program(lowered, lambda: (jax.jit(init)(jax.random.PRNGKey(0)), jax.random.PRNGKey(1)))


def measure_raw(p: Program, env_name: str, num_envs: int, steps: int, repeats: int) -> dict:
    run = p.executable()
    state = jax.block_until_ready(run(*p.make_args()))
    sec = _median_time(lambda: run(state, jax.random.PRNGKey(2)), repeats)
    return {"env": env_name, "num_envs": num_envs, "steps_per_s": num_envs * steps / sec, "compile_s": p.compile_s}


def fused_programs(env_name: str, cfg: PPOConfig, updates: int, breakdown: bool) -> dict[str, Program]:
    """Our whole training program (`updates` PPO updates in one call) and, for the time
    breakdown, the rollout alone (policy forward + physics, no update)."""
    learner = make_learner(envs.make(env_name), cfg)
    key = jax.random.PRNGKey(0)
    init = jax.jit(learner.init)
    abstract = jax.eval_shape(learner.init, cfg, key)
    out = {
        "train": Program(
            jax.jit(learner.updates, static_argnums=2).lower(cfg, abstract, updates), lambda: (cfg, init(cfg, key))
        )
    }
    if breakdown:

        def rollout_only(s, k):
            return rollout.rollout(
                learner.env, learner.nets, cfg, s.params, s.obs_stats, s.value_stats, s.env_state, k
            )[0]

        out["rollout"] = Program(
            jax.jit(rollout_only).lower(abstract, key), lambda: (init(cfg, key), jax.random.PRNGKey(3))
        )
    return out


def warm_train(p: Program) -> tuple[Any, tuple]:
    """(compiled training program, its (config, state) arguments) after one untimed call,
    so that first-call transfers and allocations stay out of any timing or trace."""
    run = p.executable()
    cfg_arg, state = p.make_args()
    state, _ = jax.block_until_ready(run(cfg_arg, state))
    return run, (cfg_arg, state)


def measure_fused(
    progs: dict[str, Program],
    env_name: str,
    cfg: PPOConfig,
    updates: int,
    repeats: int,
    raw_steps_per_s: float | None = None,
) -> dict:
    """Steps/s after compile; with a "rollout" program and the raw physics speed of the
    same env and num_envs, also the time per update by ablation."""
    p = progs["train"]
    run, (cfg_arg, state) = warm_train(p)
    mem = run.memory_analysis()
    sec = _median_time(lambda: run(cfg_arg, state)[1], repeats)
    out = {
        "env": env_name,
        "num_envs": cfg.num_envs,
        "steps_per_s": updates * cfg.batch_size / sec,
        "compile_s": p.compile_s,
        "program_bytes": int(mem.temp_size_in_bytes + mem.argument_size_in_bytes + mem.output_size_in_bytes)
        if mem
        else None,
    }
    if "rollout" in progs and raw_steps_per_s:
        roll = progs["rollout"].executable()
        args = progs["rollout"].make_args()
        jax.block_until_ready(roll(*args))
        t_roll = _median_time(lambda: roll(*args), repeats)
        t_phys, t_update = cfg.batch_size / raw_steps_per_s, sec / updates
        out["breakdown_s_per_update"] = {
            "physics": t_phys,
            "policy_forward_and_sampling": max(t_roll - t_phys, 0.0),
            "gae_and_sgd": max(t_update - t_roll, 0.0),
            "total": t_update,
        }
    return out


def brax_speed(env_name: str, cfg: PPOConfig, updates: int, repeats: int, quick: bool, ours: Program) -> dict:
    """Brax's ppo.train on our env against our program `ours`, both under `cfg` (the
    Brax-matched config `ours` was built with): env steps/s after compile. Brax runs
    1 + `repeats` epochs of `updates` updates each; its first epoch includes its compile, so
    its speed is the median training/sps of the others."""
    from experiments.bench.brax_baseline import brax_train

    mine = measure_fused({"train": ours}, env_name, cfg, updates, repeats)
    brax = brax_train(
        envs.make(env_name),
        cfg,
        (1 + repeats) * updates * cfg.batch_size,
        num_evals=2 + repeats,
        eval_envs=8 if quick else 128,
    )
    brax_sps = brax_steps_per_s(brax["train_sps"])
    return {
        "env": env_name,
        "num_envs": cfg.num_envs,
        "ours_steps_per_s": mine["steps_per_s"],
        "brax_steps_per_s": brax_sps,
        "speedup": mine["steps_per_s"] / brax_sps,
        "brax_epoch_steps_per_s": brax["train_sps"],
        "brax_wall_s": brax["wall_s"],
        "ours_compile_s": mine["compile_s"],
    }


def sweep_scaling(
    env_name: str, points: int, seeds: int, num_envs: int, updates: int, repeats: int, quick: bool
) -> dict:
    env = envs.make(env_name)
    base = bench_config(env_name, num_envs, quick)
    configs = [base.replace(learning_rate=float(lr)) for lr in np.geomspace(1e-4, 3e-3, points)]
    learner = make_learner(env, base)
    flat = [c for c in configs for _ in range(seeds)]
    keys = jnp.stack([jax.random.PRNGKey(s) for _ in configs for s in range(seeds)])
    cfg_b = runner.stack_trees(flat)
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
        "env": env_name,
        "grid": f"{points} values x {seeds} seeds",
        "num_envs_per_config": num_envs,
        "updates": updates,
        "grid_s": grid_s,
        "sequential_s": seq_s,
        "speedup": seq_s / grid_s,
        "compile_grid_s": compile_grid,
        "compile_one_s": compile_one,
        "speedup_incl_compile_per_separate_run": (seq_s + len(flat) * compile_one) / (grid_s + compile_grid),
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--sections", default=",".join(SECTIONS))
    p.add_argument("--envs", default="pendulum,biped,franka_reach,franka_lift")
    p.add_argument("--num-envs", default="1024,4096,16384", help="env counts for the raw and fused sections")
    p.add_argument("--steps", type=int, default=100, help="raw-physics scan length")
    p.add_argument("--updates", type=int, default=5, help="updates per timed fused call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--workers", type=int, default=8, help="programs compiled in parallel")
    p.add_argument("--brax-num-envs", type=int, default=4096, help="env count of the Brax speed comparison")
    p.add_argument("--brax-updates", type=int, default=20, help="updates per timed epoch in the Brax speed comparison")
    p.add_argument(
        "--race-set",
        action="append",
        default=None,
        help="env option for the race of every env in --envs (repeatable); default: "
        + "; ".join(f"{e}: {','.join(o)}" for e, o in RACE_OPTIONS.items()),
    )
    sizes = "; ".join(f"{e}: {n:,} envs, {t:,} steps" for e, (n, t) in RACE_SIZES.items())
    p.add_argument("--race-steps", type=int, default=None, help=f"env steps per side; default per env: {sizes}")
    p.add_argument("--race-evals", type=int, default=25, help="return reports per side in the race")
    p.add_argument(
        "--race-caches",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="race twice in fresh processes, on an empty then a filled JAX cache shared by both sides "
        "(--no-race-caches: once, in this process)",
    )
    p.add_argument(
        "--compile-parts",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the compile section also times each part of the update cold, in one more process per env "
        "(--no-compile-parts: the starts only, about half the section's time)",
    )
    p.add_argument("--race-num-envs", type=int, default=None, help="default per env (see --race-steps)")
    p.add_argument(
        "--race-threshold",
        default=None,
        help="a return, or 'common' (the highest return both sides reach); default: "
        + "; ".join(f"{e}: {t}" for e, t in RACE_THRESHOLDS.items())
        + "; others: common",
    )
    p.add_argument("--sweep-env", default="pendulum")
    p.add_argument("--sweep-updates", type=int, default=10)
    p.add_argument("--scaling-env", default="franka_reach")
    p.add_argument("--scaling-max", type=int, default=65536)
    p.add_argument("--profile-env", default="franka_reach")
    p.add_argument("--profile-num-envs", type=int, default=4096)
    p.add_argument(
        "--merge",
        action="store_true",
        help="keep the sections and table rows of an existing --out/benchmarks.json that this run does not measure",
    )
    p.add_argument("--quick", action="store_true", help="tiny CPU smoke run")
    p.add_argument("--out", default="docs")
    args = cli.parse_args(p, argv)
    sections = args.sections.split(",")
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        p.error(f"--sections: unknown {unknown}; allowed: {','.join(SECTIONS)}")
    if "race" in sections and args.race_evals < 3:  # a speed after compile needs two chunks after the first
        p.error(f"--race-evals must be >= 3, got {args.race_evals}")
    env_names = args.envs.split(",")
    unknown = [e for e in env_names if e not in ENV_PRESETS]
    if unknown:
        p.error(f"--envs: unknown {unknown}; allowed: {','.join(ENV_PRESETS)}")
    try:  # the races of every env are checked before anything compiles
        races = (
            {e: (race_options(e, args.race_set), race_threshold(e, args.race_threshold)) for e in env_names}
            if "race" in sections
            else {}
        )
    except ValueError as e:
        p.error(str(e))
    counts = [int(n) for n in args.num_envs.split(",")]
    if args.quick:
        counts = [16]
        args.steps, args.updates, args.repeats, args.brax_num_envs, args.brax_updates = 8, 1, 1, 16, 2
        args.race_steps, args.race_num_envs, args.race_evals, args.sweep_updates, args.scaling_max = (
            16 * 8 * 7,
            16,
            3,
            1,
            32,
        )
        args.profile_num_envs = 16
    name = "benchmarks_quick" if args.quick else "benchmarks"
    json_path, md_path = os.path.join(args.out, f"{name}.json"), os.path.join(args.out, f"{name}.md")
    info = device_info()
    previous = json.load(open(json_path)) if os.path.exists(json_path) else None
    if (
        previous and previous["info"]["platform"] != info["platform"]
    ):  # never replace a GPU's results with another platform's
        kept = previous["info"]
        p.error(
            f"--out {args.out}: {json_path} holds results measured on {kept['device']} ({kept['platform']}), "
            f"and this run is on {info['platform']}; pass another --out to keep them"
        )
    results = {"info": info, "args": vars(args), "measured": {}}
    earlier = {}  # section -> rows (or dict) of the earlier run, each stamped with where it was measured
    if args.merge and previous:
        for s in SECTIONS:
            if s in previous:
                stamp = previous.get("measured", {}).get(s, previous["info"])
                if isinstance(previous[s], list):
                    earlier[s] = [{"measured": stamp, **r} for r in previous[s]]
                else:
                    earlier[s] = previous[s]
                if s not in sections:  # kept whole: the section's stamp says where it was measured
                    results[s] = previous[s]
                    results["measured"][s] = stamp
    os.makedirs(args.out, exist_ok=True)
    bench = Bench(args, env_names, counts, races, results, earlier, info, json_path, md_path)
    for section, run_section in RUNNERS.items():  # in this order: fused reads raw's speeds
        if section in sections:
            run_section(bench)
    bench.save()
    print(f"[bench] wrote {json_path} and {md_path} in {results['total_s']:.0f} s")


@dataclasses.dataclass
class Bench:
    """One benchmark run: its arguments, the results so far, and how they are written."""

    args: argparse.Namespace
    env_names: list[str]
    counts: list[int]  # env counts of the raw and fused sections
    races: dict  # env -> (options, threshold)
    results: dict
    earlier: dict  # section -> rows (or dict) of the earlier run, each stamped with where it was measured
    info: dict
    json_path: str
    md_path: str
    t_start: float = dataclasses.field(default_factory=time.time)
    raw_speed: dict = dataclasses.field(default_factory=dict)  # (env, num_envs) -> raw env steps/s
    fused_rows: dict = dataclasses.field(default_factory=dict)  # (env, num_envs) -> a fused row, measured once

    def save(self, section: str | None = None) -> None:
        """Write the JSON and markdown after every section, so a run cut short keeps what it measured."""
        from experiments.bench.report import markdown

        results = self.results
        if section:
            results["measured"][section] = self.info
            if isinstance(results[section], list) and section in self.earlier:
                results[section] = merge_rows(self.earlier[section], results[section])
        results["total_s"] = time.time() - self.t_start
        with open(self.json_path, "w") as f:
            json.dump(results, f, indent=1)
        previous = open(self.md_path).read() if os.path.exists(self.md_path) else ""
        with open(self.md_path, "w") as f:
            f.write(markdown(results, previous))

    def add(self, section: str, row) -> None:
        """Log a section's row (appended to its list) and save."""
        print(
            f"[bench] {section}",
            json.dumps(row if section != "race" else {k: v for k, v in row.items() if k not in ("ours", "brax")}),
        )
        if isinstance(self.results.get(section), list):
            self.results[section].append(row)
        else:
            self.results[section] = row
        self.save(section)


def _raw_steps(b: Bench, env_name: str, num_envs: int) -> tuple[int, int]:
    """(steps per raw call, rollout length): --steps rounded up to whole rollouts of the env's bench config."""
    rollout_length = bench_config(env_name, num_envs, b.args.quick).rollout_length
    return -(-b.args.steps // rollout_length) * rollout_length, rollout_length


def run_raw(b: Bench) -> None:
    jobs = [(e, n) for e in b.env_names for n in b.counts]
    progs = [raw_program(e, n, *_raw_steps(b, e, n)) for e, n in jobs]
    compile_all(progs, b.args.workers)
    b.results["raw"] = []
    for (e, n), prog in zip(jobs, progs):
        row = measure_raw(prog, e, n, _raw_steps(b, e, n)[0], b.args.repeats)
        b.raw_speed[(e, n)] = row["steps_per_s"]
        prog.compiled = None
        b.add("raw", row)


def run_resets(b: Bench) -> None:
    """Per env at the reference env count: raw and fused with the reset pool and with a
    fresh reset at every step, and the task alone, compiled together and run one by one."""
    n = 4096 if 4096 in b.counts else b.counts[0]
    b.results["resets"] = []
    for e in b.env_names:
        steps, rollout_length = _raw_steps(b, e, n)
        cfg = bench_config(e, n, b.args.quick)
        raw = {mode: raw_program(e, n, steps, rollout_length, mode) for mode in ("task", "pool", "per_step")}
        fused = {
            pool: fused_programs(e, cfg.replace(reset_pool=pool), b.args.updates, False)["train"]
            for pool in (True, False)
        }
        compile_all(list(raw.values()) + list(fused.values()), b.args.workers)
        speed = {m: measure_raw(p, e, n, steps, b.args.repeats)["steps_per_s"] for m, p in raw.items()}
        trained = {
            ("pool" if pool else "per_step"): measure_fused(
                {"train": p}, e, cfg.replace(reset_pool=pool), b.args.updates, b.args.repeats
            )["steps_per_s"]
            for pool, p in fused.items()
        }
        b.add(
            "resets",
            {
                "env": e,
                "num_envs": n,
                "preset": ENV_PRESETS[e],
                "task_steps_per_s": speed["task"],
                "raw_steps_per_s": {m: speed[m] for m in ("pool", "per_step")},
                "fused_steps_per_s": trained,
                "ratio_to_raw": {m: trained[m] / speed[m] for m in trained},
                "ratio_to_task": {m: trained[m] / speed["task"] for m in trained},
                "fused_speedup": trained["pool"] / trained["per_step"],
            },
        )


def _fused_rows(b: Bench, key: str, jobs) -> None:
    """jobs: (env, num_envs, breakdown) -> rows of measure_fused, OOM rows for what does not fit."""
    todo = [(e, n, bd) for e, n, bd in jobs if (e, n) not in b.fused_rows]
    progs = dict(
        zip(todo, (fused_programs(e, bench_config(e, n, b.args.quick), b.args.updates, bd) for e, n, bd in todo))
    )
    compile_all([q for d in progs.values() for q in d.values()], b.args.workers)
    b.results[key] = []
    for e, n, bd in jobs:
        if (e, n) in b.fused_rows:
            b.add(key, b.fused_rows[(e, n)])
            continue
        d = progs[(e, n, bd)]
        try:
            r = measure_fused(
                d, e, bench_config(e, n, b.args.quick), b.args.updates, b.args.repeats, b.raw_speed.get((e, n))
            )
        except Exception as err:  # noqa: BLE001 - the largest size that fits is the answer
            if not runner.is_oom(err):
                raise
            r = {"env": e, "num_envs": n, "error": "out of memory"}
        r["preset"] = ENV_PRESETS[e]
        if (e, n) in b.raw_speed and "steps_per_s" in r:
            r["ratio_to_raw"] = r["steps_per_s"] / b.raw_speed[(e, n)]
        d.clear()
        b.fused_rows[(e, n)] = r
        b.add(key, r)


def run_fused(b: Bench) -> None:
    ref = 4096 if 4096 in b.counts else b.counts[0]
    _fused_rows(b, "fused", [(e, n, n == ref) for e in b.env_names for n in b.counts])


def run_scaling(b: Bench) -> None:
    env = b.env_names[0] if b.args.quick else b.args.scaling_env
    sizes = [16 if b.args.quick else 256]
    while sizes[-1] * 2 <= b.args.scaling_max:
        sizes.append(sizes[-1] * 2)
    _fused_rows(b, "scaling", [(env, n, False) for n in sizes])


def run_profile(b: Bench) -> None:
    from experiments.bench.profile import profile_program

    env = b.env_names[0] if b.args.quick else b.args.profile_env
    cfg = bench_config(env, b.args.profile_num_envs, b.args.quick)
    prog = fused_programs(env, cfg, b.args.updates, False)["train"]
    # XLA's command buffers run runs of kernels as one CUDA graph, whose trace events lose
    # their HLO op, so with them on most time is unattributed. Off for this program only
    # (on an H100 its time per update was the same either way: 62.8 vs 62.9 ms).
    prog.compiler_options = {"xla_gpu_enable_command_buffer": ""}
    # An executable from the persistent compilation cache may have lost the HLO metadata
    # (op_name) that the attribution reads, so this one program is compiled afresh.
    cache_on = jax.config.jax_enable_compilation_cache
    jax.config.update("jax_enable_compilation_cache", False)
    try:
        compile_all([prog], 1)
    finally:
        jax.config.update("jax_enable_compilation_cache", cache_on)
    run, run_args = warm_train(prog)
    row = {
        "env": env,
        "preset": ENV_PRESETS[env],
        "num_envs": cfg.num_envs,
        "updates": b.args.updates,
        "compiler_options": prog.compiler_options,
    }
    try:
        row.update(profile_program(run, run_args, b.args.updates))
    except RuntimeError as e:  # a trace we cannot attribute is reported, not fatal to the benchmark
        row["error"] = str(e)
    b.add("profile", row)


def run_brax(b: Bench) -> None:
    cfgs = [bench_config(e, b.args.brax_num_envs, b.args.quick, brax_matched=True) for e in b.env_names]
    progs = [fused_programs(e, c, b.args.brax_updates, False)["train"] for e, c in zip(b.env_names, cfgs)]
    compile_all(progs, b.args.workers)
    b.results["brax"] = []
    for e, c, prog in zip(b.env_names, cfgs, progs):
        row = brax_speed(e, c, b.args.brax_updates, b.args.repeats, b.args.quick, prog)
        prog.compiled = None
        b.add("brax", row)


def run_compile(b: Bench) -> None:
    from experiments.bench.compile import measure_compile

    b.results["compile"] = []
    demo = presets.get("demo")  # the README's `make demo`, at its own size
    b.add(
        "compile",
        measure_compile(
            demo.env, "demo", b.counts[-1] if b.args.quick else demo.build_config().num_envs, b.args.quick, parts=False
        ),
    )
    for e in b.env_names:
        b.add(
            "compile",
            measure_compile(
                e, ENV_PRESETS[e], b.counts[-1] if b.args.quick else 4096, b.args.quick, parts=b.args.compile_parts
            ),
        )


def run_race(b: Bench) -> None:
    b.results["race"] = []  # one row per env; --merge keeps the other envs' rows
    for e, (options, threshold) in b.races.items():
        num_envs, steps = RACE_SIZES[e]
        b.add(
            "race",
            (race_with_caches if b.args.race_caches else brax_race)(
                e,
                b.args.race_num_envs or num_envs,
                b.args.race_steps or steps,
                threshold,
                b.args.quick,
                options,
                b.args.race_evals,
            ),
        )


def run_sweep(b: Bench) -> None:
    q = b.args.quick
    b.add(
        "sweep",
        sweep_scaling(
            b.args.sweep_env, 2 if q else 8, 2 if q else 4, 16 if q else 512, b.args.sweep_updates, b.args.repeats, q
        ),
    )


# every section's runner, in the order they run
RUNNERS = {
    "raw": run_raw,
    "fused": run_fused,
    "resets": run_resets,
    "scaling": run_scaling,
    "profile": run_profile,
    "brax": run_brax,
    "compile": run_compile,
    "race": run_race,
    "sweep": run_sweep,
}


if __name__ == "__main__":
    main()

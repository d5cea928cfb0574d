"""The `compile` section: what a user waits for before the first update, per task preset.

Each measurement is a fresh process that trains the env's benchmark preset for one update
through `runner.run` (as `python -m ppo_mjx.train` does): once with an empty persistent
compilation cache (cold), then again with the same cache (warm). It reports the seconds
XLA spent compiling (JAX's backend-compile events), the wall-clock from `runner.run` to
the end of the first update (compile included), and the cache hits.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

_PROBE = """
import json, sys, time
from jax import monitoring
compile_s, hits = [], []
monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: compile_s.append(secs) if name == "/jax/core/compile/backend_compile_duration" else None)
monitoring.register_event_listener(lambda name, **kw: hits.append(name) if name.endswith("cache_hits") else None)
env, num_envs, quick, cache = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1", sys.argv[4]
from ppo_mjx import compile_cache, runner
from experiments.bench import ENV_PRESETS, bench_config
compile_cache.enable(cache)
cfg = bench_config(env, num_envs, quick)
cfg = cfg.replace(total_steps=cfg.batch_size)  # one update
t = time.perf_counter()
runner.run(runner.Experiment(env=env, configs=[cfg], seeds=[0]), progress=False, tensorboard=False)
print("RESULT", json.dumps({"compile_s": sum(compile_s), "first_update_s": time.perf_counter() - t,
                            "cache_hits": len(hits)}))
"""


def _probe(env: str, num_envs: int, quick: bool, cache: str) -> dict:
    return _run(_PROBE, env, str(num_envs), "1" if quick else "0", cache)


# Where a cold compile goes: the XLA compile seconds of the update's parts, and of the whole
# update with its loop counts cut (the solver's iterations, the substeps, the epochs x
# mini-batches), all cold (no persistent cache) in one fresh process.
_PARTS = """
import json, sys, time
import jax
jax.config.update("jax_enable_compilation_cache", False)  # every part compiles cold
from ppo_mjx import rollout
from ppo_mjx.train import make_learner
from experiments.bench import bench_config
import envs
env_name, num_envs, quick = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
cfg = bench_config(env_name, num_envs, quick)

def seconds(fn, *args):
    t = time.perf_counter()
    jax.jit(fn).lower(*args).compile()
    return time.perf_counter() - t

def learner_for(cfg, **options):
    learner = make_learner(envs.make(env_name, **options), cfg)
    return learner, learner.init(cfg, jax.random.PRNGKey(0))

learner, state = learner_for(cfg)
action = jax.numpy.zeros((cfg.num_envs, learner.env.action_size))
parts = {
    "physics": seconds(learner.env.step, state.env_state, action),
    "rollout": seconds(lambda c, s: rollout.rollout(learner.env, learner.nets, c, s.params, s.obs_stats,
                                                    s.value_stats, s.env_state, s.key), cfg, state),
    "update": seconds(learner.update, cfg, state),
}
for name, options, changes in (("update_solver_1_iteration", {"solver_iterations": 1, "ls_iterations": 1}, {}),
                               ("update_1_substep", {"substeps": 1}, {}),
                               ("update_1_epoch_1_minibatch", {}, {"num_epochs": 1, "num_minibatches": 1})):
    c = cfg.replace(**changes)
    other, other_state = learner_for(c, **options)
    parts[name] = seconds(other.update, c, other_state)
print("RESULT", json.dumps(parts))
"""


def _run(script: str, *args: str) -> dict:
    """Run a probe script in a fresh process; its last "RESULT {json}" line."""
    proc = subprocess.run([sys.executable, "-c", script, *args], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": ROOT})
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode or not lines:
        raise RuntimeError(f"compile probe {args} failed: {proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def measure_compile(env: str, preset: str, num_envs: int, quick: bool, parts: bool = True) -> dict:
    """Cold and warm compile of `env`'s benchmark preset at `num_envs`, each in a fresh process,
    and (with `parts`) the cold compile seconds of the update's parts and cut variants (`_PARTS`)."""
    with tempfile.TemporaryDirectory() as cache:
        cold = _probe(env, num_envs, quick, cache)
        warm = _probe(env, num_envs, quick, cache)
    row = {"env": env, "preset": preset, "num_envs": num_envs,
           "cold_compile_s": cold["compile_s"], "cold_first_update_s": cold["first_update_s"],
           "warm_compile_s": warm["compile_s"], "warm_first_update_s": warm["first_update_s"],
           "warm_cache_hits": warm["cache_hits"]}
    return {**row, "parts_compile_s": _run(_PARTS, env, str(num_envs), "1" if quick else "0")} if parts else row

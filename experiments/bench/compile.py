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
    proc = subprocess.run([sys.executable, "-c", _PROBE, env, str(num_envs), "1" if quick else "0", cache],
                          cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode or not lines:
        raise RuntimeError(f"compile probe of {env} failed: {proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def measure_compile(env: str, preset: str, num_envs: int, quick: bool) -> dict:
    """Cold and warm compile of `env`'s benchmark preset at `num_envs`, each in a fresh process."""
    with tempfile.TemporaryDirectory() as cache:
        cold = _probe(env, num_envs, quick, cache)
        warm = _probe(env, num_envs, quick, cache)
    return {"env": env, "preset": preset, "num_envs": num_envs,
            "cold_compile_s": cold["compile_s"], "cold_first_update_s": cold["first_update_s"],
            "warm_compile_s": warm["compile_s"], "warm_first_update_s": warm["first_update_s"],
            "warm_cache_hits": warm["cache_hits"]}

"""The `compile` section: what a user waits for before the first update, per task preset.

Each measurement is a fresh process that trains a preset for one update through
`runner.run` (as `python -m ppo_mjx.train` does), four times on one cache directory: the
executable cache off, with an empty cache (cold) and again with JAX's persistent
compilation cache filled (warm: tracing and lowering still run); then the executable cache
on, once to store the exported programs (store: traced, and compiled afresh, since an
exported program is a different XLA module) and once more (warm_exe: the stored programs
are loaded, and their compile is JAX's cache's hit).
It reports the seconds XLA spent compiling (JAX's backend-compile events), the wall-clock
from `runner.run` and from the process start to the end of the first update, JAX's cache
hits and the executables loaded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

_PROBE = """
import time
T0 = time.perf_counter()  # before jax, mujoco and the project are imported
import json, sys
from jax import monitoring
compile_s, hits, loaded = [], [], []
monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: compile_s.append(secs) if name == "/jax/core/compile/backend_compile_duration" else None)
monitoring.register_event_listener(lambda name, **kw: hits.append(name) if name.endswith("cache_hits") else
                                   loaded.append(name) if name == "/ppo_mjx/executable_loaded" else None)
env, preset, num_envs, quick, cache = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1", sys.argv[5]
from ppo_mjx import compile_cache, presets, runner
from experiments.bench import bench_config
compile_cache.enable(cache)
cfg = bench_config(env, num_envs, quick, preset=preset)
cfg = cfg.replace(total_steps=cfg.batch_size)  # one update
t = time.perf_counter()
runner.run(runner.Experiment(env=env, configs=[cfg], seeds=[0], env_options=presets.get(preset).env_options),
           progress=False, tensorboard=False)
now = time.perf_counter()
print("RESULT", json.dumps({"compile_s": sum(compile_s), "first_update_s": now - t, "from_start_s": now - T0,
                            "cache_hits": len(hits), "executables_loaded": len(loaded)}))
"""

# the starts of a compile row, in order on one cache: the path before programs were stored
# (cold, then warm), then with the executable cache (store, then warm_exe)
STARTS = {
    "cold": {"PPO_MJX_EXECUTABLE_CACHE": "off"},
    "warm": {"PPO_MJX_EXECUTABLE_CACHE": "off"},
    "store": {},
    "warm_exe": {},
}


def _probe(env: str, preset: str, num_envs: int, quick: bool, cache: str, environ: dict) -> dict:
    return run_probe(_PROBE, env, preset, str(num_envs), "1" if quick else "0", cache, environ=environ)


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


def search_path() -> str:
    """PYTHONPATH for a probe: the project first, then the caller's entries (where the
    dependencies may live, as on the GPU machine, which installs them into a --target folder)."""
    return os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH")) if p)


def run_probe(script: str, *args: str, environ: dict | None = None) -> dict:
    """Run a probe script in a fresh process (with `environ` added); its last "RESULT {json}" line."""
    proc = subprocess.run(
        [sys.executable, "-c", script, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": search_path(), **(environ or {})},
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode or not lines:
        raise RuntimeError(f"compile probe {args} failed: {proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("RESULT ") :])


def measure_compile(env: str, preset: str, num_envs: int, quick: bool, parts: bool = True) -> dict:
    """Cold and warm starts of `env` under `preset` at `num_envs`, each in a fresh process
    sharing one cache (STARTS), and (with `parts`) the cold compile seconds of the update's parts and cut
    variants (`_PARTS`)."""
    with tempfile.TemporaryDirectory() as cache:
        runs = {start: _probe(env, preset, num_envs, quick, cache, environ) for start, environ in STARTS.items()}
    row = {"env": env, "preset": preset, "num_envs": num_envs}
    for start, r in runs.items():
        row.update(
            {
                f"{start}_compile_s": r["compile_s"],
                f"{start}_first_update_s": r["first_update_s"],
                f"{start}_from_start_s": r["from_start_s"],
            }
        )
    row.update(
        warm_cache_hits=runs["warm"]["cache_hits"],
        warm_exe_loaded=runs["warm_exe"]["executables_loaded"],
        store_exe_loaded=runs["store"]["executables_loaded"],
    )
    return {**row, "parts_compile_s": run_probe(_PARTS, env, str(num_envs), "1" if quick else "0")} if parts else row

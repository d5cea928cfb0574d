"""Process flags, owned by the entry points (commands, `experiments`, the notebook helper,
tests), never set by importing the library (`ppo_mjx`, `envs`).

`configure()` must run before `mujoco` is imported (it picks the GL backend then) and before
JAX's first computation (XLA reads its flags then). A script of your own that renders
headless, or trains MJX on a CPU, calls it first:

    from ppo_mjx import process
    process.configure()
"""

from __future__ import annotations

import os
from ctypes.util import find_library
from importlib.util import find_spec

# CPU-only XLA flags (jax 0.10's CPU backend):
# - the fusion emitters make MJX kinematics of deep chains (the 10-body Panda) ~1000x slower;
# - the concurrency-optimized scheduler made a deadlock of vmapped inits frequent: 4 vmapped
#   Franka reach runs hung in 6 of 6 tries on 2 cores (1 in 8 with it off). Its cause was
#   found later: jaxlib's batched LAPACK QR (the orthogonal init, batched by vmap) waits
#   on XLA's thread pool while the pool is busy (gdb: a thread in _lapack.so's
#   BlockingCounter::Wait). `networks.PPONetworks.init` now inits runs one after another
#   (`sequential_vmap`), and the hang is gone even with the scheduler on (0 of 10 tries,
#   against 1 of 3 before); the flag is kept because every CPU timing so far used it.
CPU_XLA_FLAGS = ("--xla_cpu_use_fusion_emitters=false", "--xla_cpu_enable_concurrency_optimized_scheduler=false")
TINY_ENV = "PPO_MJX_TINY"  # the CPU-sized setting of the notebooks and the campaign's plan
ACCELERATOR_PLUGINS = ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm60_plugin", "libtpu")


def tiny() -> bool:
    """True when PPO_MJX_TINY is set to 1/true/yes/on (the CPU-sized setting)."""
    return os.environ.get(TINY_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def headless_gl() -> str:
    """MuJoCo's headless GL backend: EGL where libEGL exists, else OSMesa (software)."""
    return "egl" if find_library("EGL") or not find_library("OSMesa") else "osmesa"


def cpu_only() -> bool:
    """True when no JAX GPU/TPU plugin is installed (decided without starting JAX)."""
    return os.environ.get("JAX_PLATFORMS", "") == "cpu" or not any(find_spec(p) for p in ACCELERATOR_PLUGINS)


def configure() -> None:
    """Headless rendering (MUJOCO_GL, unless set) and, on a CPU-only install, CPU_XLA_FLAGS
    (each unless XLA_FLAGS already names it). Idempotent."""
    os.environ.setdefault("MUJOCO_GL", headless_gl())
    if cpu_only():
        for flag in CPU_XLA_FLAGS:
            if flag.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
                os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()

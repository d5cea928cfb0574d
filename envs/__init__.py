"""MJX robot tasks on Brax's Env/State contract, with a name registry.

    env = envs.make("pendulum", mass=(0.1, 1.0), observe_params=True)
"""
from __future__ import annotations

import importlib
import os


def _headless_gl() -> str:
    """MuJoCo's headless GL backend: EGL where libEGL exists, else OSMesa (software)."""
    from ctypes.util import find_library

    return "egl" if find_library("EGL") or not find_library("OSMesa") else "osmesa"


os.environ.setdefault("MUJOCO_GL", _headless_gl())  # set MUJOCO_GL yourself to override


def _cpu_only() -> bool:
    """True when no JAX GPU/TPU plugin is installed (decided without starting JAX)."""
    from importlib.util import find_spec

    plugins = ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm60_plugin", "libtpu")
    return os.environ.get("JAX_PLATFORMS", "") == "cpu" or not any(find_spec(p) for p in plugins)


# CPU-only XLA flags, set before JAX starts (jax 0.10's CPU backend):
# - the fusion emitters make MJX kinematics of deep chains (the 10-body Panda) ~1000x slower;
# - the concurrency-optimized scheduler made a deadlock of vmapped inits frequent: 4 vmapped
#   Franka reach runs hung in 6 of 6 tries on 2 cores (1 in 8 with it off). Its cause was
#   found later: jaxlib's batched LAPACK QR (the orthogonal init, batched by vmap) waits
#   on XLA's thread pool while the pool is busy (gdb: a thread in _lapack.so's
#   BlockingCounter::Wait). `networks.init_params` now inits runs one after another
#   (`sequential_vmap`), and the hang is gone even with the scheduler on (0 of 10 tries,
#   against 1 of 3 before); the flag is kept because every CPU timing so far used it.
_CPU_FLAGS = ("--xla_cpu_use_fusion_emitters=false", "--xla_cpu_enable_concurrency_optimized_scheduler=false")
if _cpu_only():
    for _flag in _CPU_FLAGS:
        if _flag.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
            os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _flag).strip()
from typing import Any

from envs.base import MjxTask, Param, option_names as _class_option_names
from envs.wrappers import TrainingWrapper, wrap

# name -> "module:Class", imported lazily so one task's import cost is not paid by all.
_REGISTRY: dict[str, str] = {
    "pendulum": "envs.pendulum:Pendulum",
    "biped": "envs.biped:Biped",
    "franka_reach": "envs.franka:FrankaReach",
    "franka_lift": "envs.franka:FrankaLift",
}


def register(name: str, target: str | type) -> None:
    """Register a task class (or "module:Class" path) under `name`."""
    if isinstance(target, type):
        target = f"{target.__module__}:{target.__qualname__}"
    _REGISTRY[name] = target


def names() -> list[str]:
    return sorted(_REGISTRY)


def get_class(name: str) -> type[MjxTask]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; registered envs are {names()}")
    module, cls = _REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def merge_options(options: dict, overrides: dict) -> dict:
    """Env options with `overrides` on top; overriding reward weights join the others."""
    merged = {**options, **overrides}
    if "reward_weights" in options and "reward_weights" in overrides:
        merged["reward_weights"] = {**options["reward_weights"], **overrides["reward_weights"]}
    return merged


def option_override(key: str, value: Any) -> dict:
    """One option as constructor overrides: "reward_weights.TERM" -> {"reward_weights": {TERM: value}}."""
    if key.startswith("reward_weights."):
        return {"reward_weights": {key.split(".", 1)[1]: value}}
    return {key: value}


def option_names(name: str) -> set[str]:
    """Every option env `name` takes (constructor keywords, PARAMS, reward_weights)."""
    return _class_option_names(get_class(name))


def describe_options(name: str) -> list[tuple[str, str, Any]]:
    """(option, "traced" | "static", default) for every option of env `name`, each reward
    term as "reward_weights.TERM"; traced options can vary inside one compiled program."""
    cls = get_class(name)
    defaults = cls().options()
    rows = []
    for key, value in sorted(defaults.items()):
        items = ([(f"reward_weights.{t}", w) for t, w in value.items()] if key == "reward_weights" else [(key, value)])
        rows += [(k, "traced" if cls.is_traced(k) else "static", v) for k, v in items]
    return rows


def make(name: str, **overrides: Any) -> MjxTask:
    """Build the task `name` with constructor overrides (parameters, reward weights...)."""
    return get_class(name)(**overrides)


__all__ = ["MjxTask", "Param", "TrainingWrapper", "describe_options", "get_class", "make", "merge_options", "names",
           "option_names", "option_override", "register", "wrap"]

"""MJX robot tasks on Brax's Env/State contract, with a name registry.

    env = envs.make("pendulum", mass=(0.1, 1.0), observe_params=True)

Importing it sets no process flags: headless rendering and the CPU's XLA flags are the entry
points' (`ppo_mjx.process.configure()`).
"""

from __future__ import annotations

import importlib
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
        items = [(f"reward_weights.{t}", w) for t, w in value.items()] if key == "reward_weights" else [(key, value)]
        rows += [(k, "traced" if cls.is_traced(k) else "static", v) for k, v in items]
    return rows


def make(name: str, **overrides: Any) -> MjxTask:
    """Build the task `name` with constructor overrides (parameters, reward weights...)."""
    return get_class(name)(**overrides)


__all__ = [
    "MjxTask",
    "Param",
    "TrainingWrapper",
    "describe_options",
    "get_class",
    "make",
    "merge_options",
    "names",
    "option_names",
    "option_override",
    "register",
    "wrap",
]

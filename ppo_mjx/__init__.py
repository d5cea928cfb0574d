"""ppo-mjx: PPO on MuJoCo MJX robots, compiled to one vmappable XLA program.

Imports are lazy so that `python -m ppo_mjx.train` runs its module cleanly.
"""

import importlib

_EXPORTS = {
    "PPOConfig": "ppo_mjx.config",
    "TrainState": "ppo_mjx.train",
    "make_learner": "ppo_mjx.train",
    "make_train": "ppo_mjx.train",
    "train": "ppo_mjx.train",
    "load_policy": "ppo_mjx.evaluate",
    "evaluate": "ppo_mjx.evaluate",
}


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'ppo_mjx' has no attribute {name!r}")


__all__ = sorted(_EXPORTS)

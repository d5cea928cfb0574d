"""PPO configuration: one pytree whose *traced* fields can be vmapped over grids and
whose *static* fields (shapes, loop counts) are compile-time constants.

    cfg = PPOConfig(num_envs=256, learning_rate=1e-3)
    cfg = cfg.replace(gamma=0.995)          # still one compiled program per static part

Traced fields are pytree leaves; `jax.vmap` over a stacked config trains a grid in one
XLA program. Static fields are `pytree_node=False`: changing one means recompiling.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np
from flax import struct

from envs.base import BOOL_WORDS

SCHEDULES = {"constant": 0, "linear": 1, "kl_adaptive": 2}
MAX_UPDATES = 2**31 - 1  # the update counter is int32
ACTIVATIONS = ("tanh", "elu", "relu", "silu")

# Short names used on the command line and in sweeps -> field names.
ALIASES = {
    "lambda": "gae_lambda",
    "lam": "gae_lambda",
    "lr": "learning_rate",
    "clip": "clip_ratio",
    "entropy": "entropy_coef",
    "beta": "entropy_coef",
    "grad_norm": "max_grad_norm",
    "scheduler": "lr_schedule",
    "obs_scaler": "normalize_obs",
    "value_scaler": "normalize_value",
    "seed_offset": "seed",
}


@struct.dataclass
class PPOConfig:
    # ---------------------------------------------------------------- traced
    gamma: float = 0.99  # discount, (0, 1]
    gae_lambda: float = 0.95  # GAE lambda, [0, 1]
    learning_rate: float = 3e-4  # initial / constant Adam step size
    clip_ratio: float = 0.2  # PPO epsilon
    value_clip: float = 0.2  # beta of V + clip(Vpred - V, -beta, beta); 0 disables
    entropy_coef: float = 0.0  # entropy bonus weight (Unity's "beta")
    value_coef: float = 1.0  # value loss scale (skrl value_loss_scale)
    kl_threshold: float = 0.0  # early stop of an epoch once approx KL exceeds it; 0 disables
    max_grad_norm: float = 1.0  # global grad-norm clip; 0 disables
    lr_schedule: int = 0  # 0 constant, 1 linear anneal, 2 KL-adaptive (see SCHEDULES)
    kl_target: float = 0.01  # KL-adaptive schedule's threshold
    min_lr: float = 1e-6  # KL-adaptive clamp
    max_lr: float = 1e-2  # KL-adaptive clamp
    normalize_obs: bool = True  # running standard scaler on observations
    normalize_value: bool = True  # running standard scaler on value targets
    value_target_clip: float = 5.0  # the value scaler's clip of targets, in its units (skrl's 5); 0 disables
    reward_scale: float = 1.0  # rewards are multiplied by this before GAE
    bootstrap_truncation: bool = False  # time-limit bootstrap: r += gamma V(s_final) when truncated
    seed: int = 0  # added to the run's PRNG seed
    # ---------------------------------------------------------------- static
    num_envs: int = struct.field(pytree_node=False, default=64)
    rollout_length: int = struct.field(pytree_node=False, default=32)
    num_epochs: int = struct.field(pytree_node=False, default=5)
    num_minibatches: int = struct.field(pytree_node=False, default=4)
    total_steps: int = struct.field(pytree_node=False, default=1_000_000)
    policy_hidden: tuple[int, ...] = struct.field(pytree_node=False, default=(64, 64))
    value_hidden: tuple[int, ...] = struct.field(pytree_node=False, default=(64, 64))
    activation: str = struct.field(pytree_node=False, default="elu")
    init_log_std: float = struct.field(pytree_node=False, default=0.0)
    # finished envs restart from N fresh resets drawn once per rollout (envs.wrappers);
    # False draws N fresh resets at every step (the pre-pool behaviour, for benchmarks)
    reset_pool: bool = struct.field(pytree_node=False, default=True)

    # ------------------------------------------------------------- derived
    @property
    def batch_size(self) -> int:
        """Transitions per update: num_envs * rollout_length."""
        return self.num_envs * self.rollout_length

    @property
    def num_updates(self) -> int:
        """Updates in the run: ceil(total_steps / batch_size)."""
        return max(1, math.ceil(self.total_steps / self.batch_size))

    # ---------------------------------------------------------------- names
    @staticmethod
    def traced_fields() -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(PPOConfig) if f.metadata.get("pytree_node", True))

    @staticmethod
    def static_fields() -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(PPOConfig) if not f.metadata.get("pytree_node", True))

    @staticmethod
    def resolve(name: str) -> str:
        """Field name for `name` or its alias; unknown names raise listing the valid ones."""
        field = ALIASES.get(name, name)
        if field not in PPOConfig.traced_fields() + PPOConfig.static_fields():
            raise ValueError(
                f"unknown config field {name!r}; traced: {sorted(PPOConfig.traced_fields())}, "
                f"static: {sorted(PPOConfig.static_fields())}, aliases: {sorted(ALIASES)}"
            )
        return field

    def with_overrides(self, overrides: Mapping[str, Any]) -> "PPOConfig":
        """Replace fields given by (alias) name; strings are parsed to the field's type."""
        values = {}
        for name, value in overrides.items():
            field = self.resolve(name)
            values[field] = _coerce(field, value, getattr(self, field))
        return self.replace(**values)

    def to_dict(self) -> dict[str, Any]:
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = (
                np.asarray(v).tolist() if not isinstance(v, (str, tuple)) else (list(v) if isinstance(v, tuple) else v)
            )
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PPOConfig":
        base = cls()
        values = {k: _coerce(k, v, getattr(base, k)) for k, v in d.items()}
        return cls(**values)

    def check_same_static(self, other: "PPOConfig") -> None:
        """Raise ValueError naming the first static field where `other` differs: one compiled
        program (a grid, a learner) takes one value of each."""
        for f in PPOConfig.static_fields():
            if getattr(other, f) != getattr(self, f):
                raise ValueError(
                    f"config field {f!r} is static ({getattr(self, f)!r} vs {getattr(other, f)!r}): it cannot vary "
                    "inside one compiled program; run one program per value (experiments.sweep does this)"
                )

    def validate(self) -> "PPOConfig":
        """Raise ValueError naming the field for invalid values. Works on scalars and on
        stacked (grid) values; runs on the host before anything is compiled."""

        def check(field, ok, allowed):
            v = np.asarray(getattr(self, field))
            if not np.all(ok(v)):
                bad = v[~ok(v)] if v.ndim else v
                raise ValueError(f"config field {field!r} = {np.asarray(bad).tolist()} is invalid; allowed: {allowed}")

        for f in PPOConfig.traced_fields():
            check(f, np.isfinite, "a finite number")
        check("gamma", lambda v: (v > 0) & (v <= 1), "0 < gamma <= 1")
        check("gae_lambda", lambda v: (v >= 0) & (v <= 1), "0 <= gae_lambda <= 1")
        check("learning_rate", lambda v: v > 0, "learning_rate > 0")
        check("clip_ratio", lambda v: v > 0, "clip_ratio > 0")
        for f in (
            "value_clip",
            "entropy_coef",
            "value_coef",
            "kl_threshold",
            "max_grad_norm",
            "kl_target",
            "value_target_clip",
        ):
            check(f, lambda v: v >= 0, f"{f} >= 0")
        check("min_lr", lambda v: v > 0, "min_lr > 0")
        check("max_lr", lambda v: v >= np.asarray(self.min_lr), "max_lr >= min_lr")
        check("lr_schedule", lambda v: np.isin(v, list(SCHEDULES.values())), f"one of {SCHEDULES}")
        check("reward_scale", lambda v: v > 0, "reward_scale > 0")
        for f, lo in (
            ("num_envs", 1),
            ("rollout_length", 1),
            ("num_epochs", 1),
            ("num_minibatches", 1),
            ("total_steps", 1),
        ):
            v = getattr(self, f)
            if not isinstance(v, int) or v < lo:
                raise ValueError(f"config field {f!r} = {v!r} is invalid; allowed: integer >= {lo}")
        if not self.batch_size <= self.total_steps <= self.batch_size * MAX_UPDATES:
            raise ValueError(
                f"config field 'total_steps' = {self.total_steps} is invalid; allowed: from one update, "
                f"num_envs * rollout_length = {self.batch_size}, to {MAX_UPDATES} updates"
            )
        if self.batch_size % self.num_minibatches:
            raise ValueError(
                f"config field 'num_minibatches' = {self.num_minibatches} does not divide "
                f"num_envs * rollout_length = {self.num_envs} * {self.rollout_length} = {self.batch_size}; "
                f"allowed: a divisor of {self.batch_size}"
            )
        if not isinstance(self.reset_pool, bool):
            raise ValueError(f"config field 'reset_pool' = {self.reset_pool!r} is invalid; allowed: true/false")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"config field 'activation' = {self.activation!r} is invalid; allowed: {ACTIVATIONS}")
        for f in ("policy_hidden", "value_hidden"):
            v = getattr(self, f)
            if not v or any((not isinstance(h, int)) or h < 1 for h in v):
                raise ValueError(f"config field {f!r} = {v!r} is invalid; allowed: a non-empty tuple of positive ints")
        return self


def _coerce(field: str, value: Any, default: Any) -> Any:
    """Parse `value` (often a CLI string) to the type of `default`; a ValueError names the field."""
    try:
        return _parse(field, value, default)
    except KeyError:  # an unknown schedule name
        allowed = sorted(SCHEDULES)
    except (TypeError, ValueError):
        kind = {tuple: "integers like 256,128", bool: "true/false", int: "an integer", float: "a number"}
        allowed = next((v for t, v in kind.items() if isinstance(default, t)), type(default).__name__)
    raise ValueError(f"config field {field!r} = {value!r} is invalid; allowed: {allowed}")


def _parse(field: str, value: Any, default: Any) -> Any:
    """`value` as the type of `default`; any parse error is left to `_coerce` to name."""
    if field == "lr_schedule" and isinstance(value, str) and not value.lstrip("-").isdigit():
        return SCHEDULES[value]
    if isinstance(default, tuple):
        if isinstance(value, str):
            value = [v for v in value.replace("x", ",").strip("()[] ").split(",") if v.strip()]
        return tuple(int(v) for v in value)
    if isinstance(default, bool):
        if isinstance(value, str):
            if value.lower() not in BOOL_WORDS:
                raise ValueError(value)
            return BOOL_WORDS[value.lower()]
        return value if np.ndim(value) else bool(value)
    if isinstance(default, int):
        if isinstance(value, str):
            value = float(value)
        if np.ndim(value):
            return np.asarray(value)
        if float(value) != int(value):
            raise ValueError(value)
        return int(value)
    if isinstance(default, float):
        return float(value) if not np.ndim(value) else np.asarray(value, dtype=np.float32)
    return value

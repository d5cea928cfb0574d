"""Running standard scaler (like skrl's RunningStandardScaler), as a pytree + pure functions."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

EPSILON = 1e-8
CLIP = 5.0


@struct.dataclass
class RunningStats:
    mean: jax.Array  # [D]
    var: jax.Array  # [D]
    count: jax.Array  # []


def init(size: int) -> RunningStats:
    return RunningStats(jnp.zeros((size,)), jnp.ones((size,)), jnp.asarray(EPSILON))


def update(stats: RunningStats, x: jax.Array) -> RunningStats:
    """Merge a batch x [B, D] (or [B]) with the parallel-variance formula (Chan et al.)."""
    x = x.reshape(-1, stats.mean.shape[0])
    batch_mean, batch_var, n = x.mean(0), x.var(0), x.shape[0]
    total = stats.count + n
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * n / total
    m2 = stats.var * stats.count + batch_var * n + delta**2 * stats.count * n / total
    return RunningStats(mean, m2 / total, total)


def normalize(stats: RunningStats, x: jax.Array, enabled=True, clip=CLIP) -> jax.Array:
    """(x - mean) / sqrt(var + eps), clipped to +-clip (0: not clipped); identity where
    `enabled` is false. `clip` may be traced."""
    y = (x - stats.mean) / jnp.sqrt(stats.var + EPSILON)
    y = jnp.where(clip > 0, jnp.clip(y, -clip, clip), y)
    return jnp.where(enabled, y, x)


def denormalize(stats: RunningStats, y: jax.Array, enabled=True) -> jax.Array:
    """Inverse of `normalize` (without the clip); identity where `enabled` is false."""
    x = y * jnp.sqrt(stats.var + EPSILON) + stats.mean
    return jnp.where(enabled, x, y)

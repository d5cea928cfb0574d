"""PPO loss (the report's Algorithm 2): clipped surrogate, clipped value, entropy."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from ppo_mjx import networks


@struct.dataclass
class Batch:
    """What SGD trains on, each leaf [B, ...] (an update's rollout flattened, or a mini-batch of it)."""

    obs: jax.Array  # [B, O] normalised
    actions: jax.Array  # [B, A]
    log_probs: jax.Array  # [B] under the rollout's policy
    values: jax.Array  # [B] the rollout's values, in value-scaler units
    returns: jax.Array  # [B] GAE targets, in value-scaler units
    advantages: jax.Array  # [B]


def approx_kl(log_ratio):
    """mean(exp(r) - 1 - r) with r = log p' - log p: []."""
    return jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio)


def policy_loss(log_ratio, advantages, clip_ratio):
    """-mean(min(A ratio, A clip(ratio, 1 - eps, 1 + eps))): []."""
    ratio = jnp.exp(log_ratio)
    surrogate = advantages * ratio
    clipped = advantages * jnp.clip(ratio, 1.0 - clip_ratio, 1.0 + clip_ratio)
    return -jnp.mean(jnp.minimum(surrogate, clipped))


def value_loss(predicted, old_values, returns, value_clip):
    """mean((R - Vpred')^2) with Vpred' = V + clip(Vpred - V, -beta, beta); beta = 0 disables."""
    clipped = old_values + jnp.clip(predicted - old_values, -value_clip, value_clip)
    predicted = jnp.where(value_clip > 0, clipped, predicted)
    return jnp.mean((returns - predicted) ** 2)


def ppo_loss(params, nets, batch: Batch, config):
    """Total loss [] and metrics of a mini-batch (`nets`: networks.PPONetworks)."""
    mean, log_std = nets.policy.apply(params["policy"], batch.obs)
    log_ratio = networks.log_prob(mean, log_std, batch.actions) - batch.log_probs
    pi_loss = policy_loss(log_ratio, batch.advantages, config.clip_ratio)
    v_loss = value_loss(nets.value.apply(params["value"], batch.obs), batch.values, batch.returns, config.value_clip)
    ent = networks.entropy(log_std)
    total = pi_loss + config.value_coef * v_loss - config.entropy_coef * ent
    return total, {"policy_loss": pi_loss, "value_loss": v_loss, "entropy": ent, "approx_kl": approx_kl(log_ratio)}

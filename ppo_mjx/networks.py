"""Flax MLPs: a Gaussian policy with state-independent log-std, and a value net."""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from ppo_mjx import normalize

LOG_STD_RANGE = (-20.0, 2.0)
_ACTIVATIONS = {"tanh": nn.tanh, "elu": nn.elu, "relu": nn.relu, "silu": nn.silu}


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int
    activation: str = "elu"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x):
        act = _ACTIVATIONS[self.activation]
        for h in self.hidden:
            x = act(nn.Dense(h, kernel_init=nn.initializers.orthogonal(jnp.sqrt(2.0)))(x))
        return nn.Dense(self.out, kernel_init=nn.initializers.orthogonal(self.out_scale))(x)


class GaussianPolicy(nn.Module):
    """obs [..., O] -> (mean [..., A], log_std [A])."""

    hidden: Sequence[int]
    action_size: int
    activation: str = "elu"
    init_log_std: float = 0.0

    @nn.compact
    def __call__(self, obs):
        mean = MLP(self.hidden, self.action_size, self.activation, out_scale=0.01)(obs)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_size,))
        return mean, jnp.clip(log_std, *LOG_STD_RANGE)


class ValueNet(nn.Module):
    """obs [..., O] -> value [...] (in the value scaler's normalised units)."""

    hidden: Sequence[int]
    activation: str = "elu"

    @nn.compact
    def __call__(self, obs):
        return MLP(self.hidden, 1, self.activation)(obs)[..., 0]


def make_networks(config, action_size: int):
    """(policy, value) modules for a PPOConfig's static sizes."""
    policy = GaussianPolicy(config.policy_hidden, action_size, config.activation, config.init_log_std)
    value = ValueNet(config.value_hidden, config.activation)
    return policy, value


def init_params(policy, value, key, obs_size: int) -> dict:
    """Both networks' parameters. Under `vmap` (a grid of runs) the runs are initialised one
    after another (`sequential_vmap`), so each gets exactly a separate run's parameters, and
    the orthogonal init's QR is never batched: jaxlib's batched CPU LAPACK spreads the batch
    over XLA's thread pool, which deadlocks on 2 cores for [256, 128, 64] networks at ~8 runs."""

    @jax.custom_batching.sequential_vmap
    def init(key):
        k_pi, k_v = jax.random.split(key)
        dummy = jnp.zeros((1, obs_size))
        return {"policy": policy.init(k_pi, dummy), "value": value.init(k_v, dummy)}

    return init(key)


def log_prob(mean, log_std, action):
    """Diagonal Gaussian log-density summed over the action axis: [...]."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def entropy(log_std):
    """Entropy of the diagonal Gaussian (state-independent): []."""
    return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))


def sample(key, mean, log_std):
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


def policy_distribution(policy, policy_params, obs_stats, obs, normalize_obs):
    """Raw obs [..., O] -> (normalised obs [..., O], mean [..., A], log_std [A]): the running
    observation scaler (where `normalize_obs`), then the policy. Every acting path uses it."""
    obs_n = normalize.normalize(obs_stats, obs, normalize_obs)
    mean, log_std = policy.apply(policy_params, obs_n)
    return obs_n, mean, log_std


def make_inference_fn(policy, normalize_obs):
    """act(policy_params, obs_stats, obs [..., O], key=None) -> action [..., A]: the policy's
    mean (deterministic) or, with `key`, a sample; for evaluation and reloaded policies."""

    def act(policy_params, obs_stats, obs, key=None):
        _, mean, log_std = policy_distribution(policy, policy_params, obs_stats, obs, normalize_obs)
        return mean if key is None else sample(key, mean, log_std)

    return act

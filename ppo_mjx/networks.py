"""Flax MLPs: a Gaussian policy with state-independent log-std, and a value net."""

from __future__ import annotations

import dataclasses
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


def log_prob(mean, log_std, action):
    """Diagonal Gaussian log-density summed over the action axis: [...]."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def entropy(log_std):
    """Entropy of the diagonal Gaussian (state-independent): []."""
    return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))


def sample(key, mean, log_std):
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


@dataclasses.dataclass(frozen=True)
class PPONetworks:
    """The policy and value modules of a config's static sizes, and every way raw observations
    reach them (the running scalers, then the networks). Parameters ({"policy", "value"}) and
    scaler statistics stay outside, in the training state."""

    policy: GaussianPolicy
    value: ValueNet

    @classmethod
    def of(cls, config, action_size: int) -> "PPONetworks":
        return cls(
            GaussianPolicy(config.policy_hidden, action_size, config.activation, config.init_log_std),
            ValueNet(config.value_hidden, config.activation),
        )

    def init(self, key, obs_size: int) -> dict:
        """Both networks' parameters. Under `vmap` (a grid of runs) the runs are initialised one
        after another (`sequential_vmap`), so each gets exactly a separate run's parameters, and
        the orthogonal init's QR is never batched: jaxlib's batched CPU LAPACK spreads the batch
        over XLA's thread pool, which deadlocks on 2 cores for [256, 128, 64] networks at ~8 runs."""

        @jax.custom_batching.sequential_vmap
        def init(key):
            k_pi, k_v = jax.random.split(key)
            dummy = jnp.zeros((1, obs_size))
            return {"policy": self.policy.init(k_pi, dummy), "value": self.value.init(k_v, dummy)}

        return init(key)

    def distribution(self, policy_params, obs_stats, obs, normalize_obs):
        """Raw obs [..., O] -> (normalised obs [..., O], mean [..., A], log_std [A]). Every
        acting path (rollout, evaluation, reloaded policies) goes through it."""
        obs_n = normalize.normalize(obs_stats, obs, normalize_obs)
        mean, log_std = self.policy.apply(policy_params, obs_n)
        return obs_n, mean, log_std

    def policy_value(self, params, obs_stats, value_stats, config, obs):
        """Raw obs [N, O] -> (obs_n [N, O], mean [N, A], log_std [A], V [N] in reward units)."""
        obs_n, mean, log_std = self.distribution(params["policy"], obs_stats, obs, config.normalize_obs)
        v = normalize.denormalize(value_stats, self.value.apply(params["value"], obs_n), config.normalize_value)
        return obs_n, mean, log_std, v

    def inference_fn(self, normalize_obs):
        """act(policy_params, obs_stats, obs [..., O], key=None) -> action [..., A]: the policy's
        mean (deterministic) or, with `key`, a sample; for evaluation and reloaded policies."""

        def act(policy_params, obs_stats, obs, key=None):
            _, mean, log_std = self.distribution(policy_params, obs_stats, obs, normalize_obs)
            return mean if key is None else sample(key, mean, log_std)

        return act

"""Acting and rollout collection: one `lax.scan` over time of the batched env."""

from __future__ import annotations


import jax
import jax.numpy as jnp
from flax import struct

from ppo_mjx import networks


@struct.dataclass
class Transition:
    """One step of every env; `rollout` stacks them time-major, each leaf [T, N, ...]."""

    obs: jax.Array  # [N, O] normalised, as the policy saw them
    raw_obs: jax.Array  # [N, O]
    actions: jax.Array  # [N, A]
    log_probs: jax.Array  # [N]
    values: jax.Array  # [N], reward units
    rewards: jax.Array  # [N], scaled, truncation-bootstrapped
    dones: jax.Array  # [N]
    episode: dict  # {return, length, **metrics} [N] of the episodes ending here (valid where done)


def rollout(env, nets, config, params, obs_stats, value_stats, env_state, key):
    """Collect `config.rollout_length` steps from the batched `env` (an envs.TrainingWrapper)
    with `nets` (networks.PPONetworks) at `params` and the scalers' statistics.

    Returns (env_state, Transition with leaves [T, N, ...]). The env's reset pool is
    refreshed first: envs finishing during these T steps restart from fresh states.
    """

    def bootstrap_value(final_obs):
        with jax.named_scope("policy"):
            return nets.policy_value(params, obs_stats, value_stats, config, final_obs)[3]

    def step(state, key):
        # Named scopes let a profile attribute device time to physics / policy / update.
        with jax.named_scope("policy"):
            obs_n, mean, log_std, v = nets.policy_value(params, obs_stats, value_stats, config, state.obs)
            action = networks.sample(key, mean, log_std)
        with jax.named_scope("physics"):
            next_state = env.step(state, action)
        reward = next_state.reward * config.reward_scale
        truncation = next_state.info["truncation"]
        # Time-limit bootstrap: a truncated episode is not terminal, so r += gamma V(s_final).
        v_final = jax.lax.cond(
            config.bootstrap_truncation & jnp.any(truncation > 0),
            bootstrap_value,
            lambda o: jnp.zeros(o.shape[:1]),
            next_state.info["final_obs"],
        )
        reward = reward + config.gamma * v_final * truncation
        return next_state, Transition(
            obs=obs_n,
            raw_obs=state.obs,
            actions=action,
            log_probs=networks.log_prob(mean, log_std, action),
            values=v,
            rewards=reward,
            dones=next_state.done,
            episode=next_state.info["episode"],
        )

    env_state = env.refresh_pool(env_state)
    return jax.lax.scan(step, env_state, jax.random.split(key, config.rollout_length))


def episode_summary(transitions: Transition, previous: dict[str, jax.Array]):
    """Mean over episodes that ended in this rollout of each `episode` entry ([T, N] -> []).
    Where none ended, the previous values are carried over. Also returns the count."""
    dones = transitions.dones
    count = dones.sum()
    means = {
        k: jnp.where(count > 0, (v * dones).sum() / jnp.maximum(count, 1.0), previous[k])
        for k, v in transitions.episode.items()
    }
    return means, count

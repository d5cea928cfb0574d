"""Batched training wrapper: vmap, time limit, episode statistics and auto-reset.

Unlike Brax's `AutoResetWrapper` (which restores each env's *first* state), a
finished env is reset with a fresh key, so initial states and randomised physical
parameters are resampled at every episode start. Everything runs inside `jit`.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

# Keys this wrapper owns in `State.info`; the task's own info is everything else.
WRAPPER_KEYS = ("steps", "total_steps", "truncation", "episode_return", "episode", "final_obs", "reset_key")


def tree_where(mask: jax.Array, on_true, on_false):
    """Leafwise where(mask, a, b); `mask` [N] (or []) broadcasts over each leaf's trailing axes."""
    def select(x, y):
        m = mask.reshape(mask.shape + (1,) * (x.ndim - mask.ndim))
        return jnp.where(m, x, y)

    return jax.tree.map(select, on_true, on_false)


def _task_state(state: State) -> State:
    return state.replace(info={k: v for k, v in state.info.items() if k not in WRAPPER_KEYS})


class TrainingWrapper(Wrapper):
    """Runs `num_envs` copies of a task in lockstep.

    `State.info` gains, per env [N]:
      steps, total_steps: steps in this episode / since the first reset.
      truncation: 1 where the episode hit the time limit without terminating.
      episode_return: return accumulated so far in the current episode.
      episode: {"return", "length", **metrics} of the episode that ended at this
        step (meaningful where `done`), metrics taken at its final step.
      final_obs: observation before auto-reset, for time-limit bootstrapping.
    """

    def __init__(self, env: Env, num_envs: int, episode_length: int | None = None):
        super().__init__(env)
        self.num_envs = int(num_envs)
        self.episode_length = int(episode_length or env.episode_length)

    def reset(self, rng: jax.Array) -> State:
        key_reset, key_next = jax.random.split(rng)
        state = jax.vmap(self.env.reset)(jax.random.split(key_reset, self.num_envs))
        zeros = jnp.zeros((self.num_envs,))
        state.info.update(
            steps=zeros,
            total_steps=zeros,
            truncation=zeros,
            episode_return=zeros,
            episode={"return": zeros, "length": zeros, **{k: jnp.zeros_like(v) for k, v in state.metrics.items()}},
            final_obs=state.obs,
            reset_key=jax.random.split(key_next, self.num_envs),
        )
        return state

    def step(self, state: State, action: jax.Array) -> State:
        nstate = jax.vmap(self.env.step)(state, action)
        steps = state.info["steps"] + 1
        terminated = nstate.done > 0
        truncated = (steps >= self.episode_length) & ~terminated
        done = terminated | truncated
        episode_return = state.info["episode_return"] + nstate.reward
        episode = {"return": episode_return, "length": steps, **nstate.metrics}

        keys = jax.vmap(jax.random.split)(state.info["reset_key"])
        fresh = jax.vmap(self.env.reset)(keys[:, 0])
        merged = tree_where(done, _task_state(fresh), _task_state(nstate))
        merged.info.update(
            steps=jnp.where(done, 0.0, steps),
            total_steps=state.info["total_steps"] + 1,
            truncation=truncated.astype(jnp.float32),
            episode_return=jnp.where(done, 0.0, episode_return),
            episode=episode,
            final_obs=nstate.obs,
            reset_key=keys[:, 1],
        )
        return merged.replace(reward=nstate.reward, done=done.astype(jnp.float32))


def wrap(env: Env, num_envs: int, episode_length: int | None = None) -> TrainingWrapper:
    """Batch `env` for training: `num_envs` copies with time limit and auto-reset."""
    return TrainingWrapper(env, num_envs, episode_length)

"""Batched training wrapper: vmap, time limit, episode statistics and auto-reset.

Unlike Brax's `AutoResetWrapper` (which restores each env's *first* state forever), a
finished env restarts from a *fresh* reset state, so initial states and randomised
physical parameters are resampled at every episode start. Everything runs inside `jit`.

Reset pool (the default). Computing `reset` for all N envs at every step and keeping it
only where an episode ended wastes > 99% of that work (episodes last 100-1,000 steps). So
`refresh_pool` draws N fresh reset states once, at the start of each rollout, and an env
that finishes during the rollout restarts from a pool entry: its k-th finish since the
refresh takes entry (i + k) mod N, i.e. its own entry first and, should it finish again
within the same rollout, its neighbour's ("rotated"). The choice of entry never looks at
the entries' contents, and every entry is an independent draw from `env.reset`, so each
episode's start has exactly the reset distribution; the only cost is that a second finish
within one rollout (episodes shorter than a rollout) can share a start with another env's
episode. `reset_pool=False` restores a fresh reset computed at every step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

# Keys this wrapper owns in `State.info`; the task's own info is everything else.
WRAPPER_KEYS = (
    "steps",
    "total_steps",
    "truncation",
    "episode_return",
    "episode",
    "final_obs",
    "reset_key",
    "reset_pool",
    "pool_uses",
)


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
      reset_key: each env's PRNG key for its next fresh reset(s).
    and, with `reset_pool`:
      reset_pool: the task's State of N fresh resets (leaves [N, ...]), see the module doc.
      pool_uses: int32 [N], finishes of each env since the pool was refreshed.
    """

    def __init__(self, env: Env, num_envs: int, episode_length: int | None = None, reset_pool: bool = True):
        super().__init__(env)
        self.num_envs = int(num_envs)
        self.episode_length = int(episode_length or env.episode_length)
        self.reset_pool = bool(reset_pool)

    def _fresh(self, reset_key: jax.Array) -> tuple[State, jax.Array]:
        """(N fresh task states, the next reset keys) from `reset_key` [N, 2]."""
        keys = jax.vmap(jax.random.split)(reset_key)
        return jax.vmap(self.env.reset)(keys[:, 0]), keys[:, 1]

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
        return self.refresh_pool(state)

    def refresh_pool(self, state: State) -> State:
        """Draw the next N fresh starts (call once per rollout; a no-op without the pool)."""
        if not self.reset_pool:
            return state
        pool, reset_key = self._fresh(state.info["reset_key"])
        info = {
            **state.info,
            "reset_pool": pool,
            "reset_key": reset_key,
            "pool_uses": jnp.zeros((self.num_envs,), jnp.int32),
        }
        return state.replace(info=info)

    def step(self, state: State, action: jax.Array) -> State:
        nstate = jax.vmap(self.env.step)(state, action)
        steps = state.info["steps"] + 1
        terminated = nstate.done > 0
        truncated = (steps >= self.episode_length) & ~terminated
        done = terminated | truncated
        episode_return = state.info["episode_return"] + nstate.reward
        episode = {"return": episode_return, "length": steps, **nstate.metrics}

        wrapper_info = {}
        if self.reset_pool:
            uses = state.info["pool_uses"]
            entry = (jnp.arange(self.num_envs) + uses) % self.num_envs
            fresh = jax.tree.map(lambda x: x[entry], state.info["reset_pool"])
            wrapper_info = {
                "reset_pool": state.info["reset_pool"],
                "pool_uses": uses + done,
                "reset_key": state.info["reset_key"],
            }
        else:
            fresh, reset_key = self._fresh(state.info["reset_key"])
            wrapper_info = {"reset_key": reset_key}
        merged = tree_where(done, fresh, _task_state(nstate))
        merged.info.update(
            steps=jnp.where(done, 0.0, steps),
            total_steps=state.info["total_steps"] + 1,
            truncation=truncated.astype(jnp.float32),
            episode_return=jnp.where(done, 0.0, episode_return),
            episode=episode,
            final_obs=nstate.obs,
            **wrapper_info,
        )
        return merged.replace(reward=nstate.reward, done=done.astype(jnp.float32))


def wrap(env: Env, num_envs: int, episode_length: int | None = None, reset_pool: bool = True) -> TrainingWrapper:
    """Batch `env` for training: `num_envs` copies with time limit and auto-reset (from a
    reset pool refreshed by `refresh_pool`, or, with `reset_pool=False`, fresh every step)."""
    return TrainingWrapper(env, num_envs, episode_length, reset_pool)

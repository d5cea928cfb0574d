"""The PPO learner as pure functions (`python -m ppo_mjx.train` runs `ppo_mjx.cli.train_main`).

    learner = make_learner(env, config)
    state = learner.init(config, key)              # TrainState
    state, metrics = learner.updates(config, state, 10)   # lax.scan over 10 updates

Every function also takes `task`, the env's traced options (`env.task_params()`: reward
weights, thresholds, physical ranges...; default: the env's own), so a grid vmaps env
options beside the config's traced fields.

`make_train(env, config)` returns PureJaxRL's `train(config, key)`: the whole run
(rollout, GAE, epochs x mini-batches, schedule, normalisers) as one program, which
`jax.vmap` turns into a grid. The host loop in `ppo_mjx.runner` only steps over chunks.
"""

from __future__ import annotations

if __name__ == "__main__":  # the command owns the process flags: set before mujoco and jax load
    from ppo_mjx import process

    process.configure()

import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

import envs as envs_lib
from envs.wrappers import tree_where
from ppo_mjx import gae as gae_lib
from ppo_mjx import losses, networks, normalize, rollout, schedules
from ppo_mjx.config import PPOConfig

ADAM_EPS = 1e-8


@struct.dataclass
class TrainState:
    params: dict  # {"policy": ..., "value": ...}
    opt_state: Any  # Adam moments over both networks
    obs_stats: normalize.RunningStats
    value_stats: normalize.RunningStats
    env_state: Any  # brax State, leaves [N, ...]
    key: jax.Array  # raw uint32 PRNG key [2]
    update: jax.Array  # int32 [], updates done
    lr: jax.Array  # [], learning rate in use (carried by the KL-adaptive schedule)
    episode_stats: dict  # {"return", "length", **metrics}: [] means of the last finished episodes


class Learner(NamedTuple):
    init: Callable  # (config, key[, task]) -> TrainState
    update: Callable  # (config, state[, task]) -> (state, metrics of one update)
    updates: Callable  # (config, state, n: static int[, active: traced int, task]) -> (state, metrics [n])
    env: Any  # the batched env (envs.TrainingWrapper)
    nets: networks.PPONetworks


def _clip_by_global_norm(grads, max_norm):
    """Scale grads so their global norm is <= max_norm; max_norm = 0 disables."""
    norm = optax.global_norm(grads)
    scale = jnp.where((max_norm > 0) & (norm > max_norm), max_norm / (norm + 1e-12), 1.0)
    return jax.tree.map(lambda g: g * scale, grads), norm


def sgd_epochs(loss_fn, adam, cfg, num_epochs: int, num_minibatches: int, params, opt_state, lr, batch, key):
    """num_epochs passes of shuffled num_minibatches Adam steps over `batch` (leaves [B, ...]).

    loss_fn(params, minibatch) -> (loss, aux), where aux holds "approx_kl". Once a mini-batch's
    KL exceeds cfg.kl_threshold, it and the epoch's remaining ones make no step (a mask). After
    each epoch the schedule's per-epoch rule (KL-adaptive) sets the lr of the next epoch, as
    skrl's scheduler does. Returns (params, opt_state, lr after the last epoch, metrics)."""
    B = jax.tree.leaves(batch)[0].shape[0]
    loss_grad = jax.value_and_grad(loss_fn, has_aux=True)

    def minibatch(lr, carry, mb):
        params, opt_state, stopped = carry
        (_, aux), grads = loss_grad(params, mb)
        # Algorithm 2, lines 8-11: once KL > threshold, this and the epoch's remaining
        # mini-batches make no update.
        skip = stopped | ((cfg.kl_threshold > 0) & (aux["approx_kl"] > cfg.kl_threshold))
        grads, grad_norm = _clip_by_global_norm(grads, cfg.max_grad_norm)
        updates, new_opt_state = adam.update(grads, opt_state, params)
        new_params = jax.tree.map(lambda p, u: p - lr * u, params, updates)
        params = tree_where(skip, params, new_params)
        opt_state = tree_where(skip, opt_state, new_opt_state)
        return (params, opt_state, skip), ({**aux, "grad_norm": grad_norm}, skip, stopped)

    def epoch(carry, key):
        params, opt_state, lr = carry
        perm = jax.random.permutation(key, B)
        mbs = jax.tree.map(lambda x: x[perm].reshape((num_minibatches, B // num_minibatches) + x.shape[1:]), batch)
        (params, opt_state, _), (aux, skipped, was_stopped) = jax.lax.scan(
            functools.partial(minibatch, lr), (params, opt_state, jnp.zeros((), bool)), mbs
        )
        # Epoch KL: mean over the mini-batches that were evaluated (up to the stop).
        evaluated = 1.0 - was_stopped.astype(jnp.float32)
        epoch_kl = (aux["approx_kl"] * evaluated).sum() / evaluated.sum()
        lr = schedules.lr_after_epoch(cfg, lr, epoch_kl)
        return (params, opt_state, lr), (aux, skipped)

    (params, opt_state, lr), (aux, skipped) = jax.lax.scan(
        epoch, (params, opt_state, lr), jax.random.split(key, num_epochs)
    )
    applied = 1.0 - skipped.astype(jnp.float32)
    n_applied = jnp.maximum(applied.sum(), 1.0)
    metrics = {k: (v * applied).sum() / n_applied for k, v in aux.items()}
    metrics["skipped_minibatches"] = skipped.sum().astype(jnp.float32)
    return params, opt_state, lr, metrics


def make_learner(env: envs_lib.MjxTask, config: PPOConfig) -> Learner:
    """Bind a task and a config's static fields; traced fields stay arguments."""
    config.validate()
    static = config
    batched_env = envs_lib.wrap(env, static.num_envs, reset_pool=static.reset_pool)
    nets = networks.PPONetworks.of(static, env.action_size)
    adam = optax.scale_by_adam(eps=ADAM_EPS)
    obs_size = env.observation_size

    def env_for(task) -> envs_lib.TrainingWrapper:
        """The batched env with `task`'s traced options (None: the env's own)."""
        return (
            batched_env
            if task is None
            else envs_lib.wrap(env.bind(task), static.num_envs, reset_pool=static.reset_pool)
        )

    def init(cfg: PPOConfig, key: jax.Array, task=None) -> TrainState:
        static.check_same_static(cfg)
        key = jax.random.fold_in(key, cfg.seed)
        k_params, k_env, key = jax.random.split(key, 3)
        params = nets.init(k_params, obs_size)
        env_state = env_for(task).reset(k_env)
        # NaN until the first episode finishes, then carried forward between finishes.
        # (strongly typed f32, like the values that replace it, so the program compiles once)
        episode_stats = {k: jnp.full((), jnp.nan, jnp.float32) for k in env_state.info["episode"]}
        return TrainState(
            params=params,
            opt_state=adam.init(params),
            obs_stats=normalize.init(obs_size),
            value_stats=normalize.init(1),
            env_state=env_state,
            key=key,
            update=jnp.zeros((), jnp.int32),
            lr=jnp.asarray(cfg.learning_rate, jnp.float32),
            episode_stats=episode_stats,
        )

    def update(cfg: PPOConfig, state: TrainState, task=None):
        key, k_roll, k_sgd = jax.random.split(state.key, 3)
        lr = schedules.lr_for_update(cfg, state.lr, state.update, static.num_updates)
        env_state, tr = rollout.rollout(
            env_for(task), nets, cfg, state.params, state.obs_stats, state.value_stats, state.env_state, k_roll
        )
        with jax.named_scope("update"):  # GAE, scalers and SGD (a profile's "update")
            last_value = nets.policy_value(state.params, state.obs_stats, state.value_stats, cfg, env_state.obs)[3]
            returns, advantages = gae_lib.gae(tr.rewards, tr.dones, tr.values, last_value, cfg.gamma, cfg.gae_lambda)
            # Value targets and old values in the (updated) value scaler's units, as skrl does.
            value_stats = normalize.update(state.value_stats, returns[..., None])
            to_value_units = lambda x: normalize.normalize(
                value_stats, x[..., None], cfg.normalize_value, cfg.value_target_clip
            )[..., 0]
            batch = losses.Batch(
                obs=tr.obs,
                actions=tr.actions,
                log_probs=tr.log_probs,
                values=to_value_units(tr.values),
                returns=to_value_units(returns),
                advantages=advantages,
            )
            batch = jax.tree.map(lambda x: x.reshape((static.batch_size,) + x.shape[2:]), batch)  # [T, N] -> [B]
            lr_used = lr
            loss_fn = lambda params, mb: losses.ppo_loss(params, nets, mb, cfg)
            params, opt_state, lr, sgd_metrics = sgd_epochs(
                loss_fn,
                adam,
                cfg,
                static.num_epochs,
                static.num_minibatches,
                state.params,
                state.opt_state,
                lr,
                batch,
                k_sgd,
            )
        episode_stats, episodes = rollout.episode_summary(tr, state.episode_stats)
        new_state = TrainState(
            params=params,
            opt_state=opt_state,
            obs_stats=normalize.update(state.obs_stats, tr.raw_obs),
            value_stats=value_stats,
            env_state=env_state,
            key=key,
            update=state.update + 1,
            lr=lr,
            episode_stats=episode_stats,
        )
        metrics = {
            **{f"episode_{k}" if k in ("return", "length") else k: v for k, v in episode_stats.items()},
            "episodes": episodes,
            **sgd_metrics,
            "lr": lr_used,  # the first epoch's (the KL-adaptive rule changes it between epochs)
            "reward_mean": tr.rewards.mean(),
            # the value scaler after this update: a runaway shows here long before a NaN
            "value_scale_mean": value_stats.mean[0],
            "value_scale_std": jnp.sqrt(value_stats.var[0]),
            "env_steps": (state.update + 1).astype(jnp.float32) * static.batch_size,
        }
        return new_state, metrics

    def updates(cfg: PPOConfig, state: TrainState, n: int, active=None, task=None):
        """`n` updates as one lax.scan -> (state, metrics [n]). With `active` (a traced int, the
        same for every run of a grid) only the first `active` are kept: the state after the
        others is discarded by a select (not a branch, which costs a host sync per update on a
        GPU) and the caller drops their metrics, so one program compiled for `n` also serves a
        shorter chunk (a static length per chunk compiled a run's last chunk again)."""
        if active is None:
            return jax.lax.scan(lambda s, _: update(cfg, s, task), state, None, length=n)

        def step(s, i):
            new, metrics = update(cfg, s, task)
            return tree_where(i < active, new, s), metrics

        return jax.lax.scan(step, state, jnp.arange(n))

    return Learner(init, update, updates, batched_env, nets)


def make_train(env: envs_lib.MjxTask, config: PPOConfig) -> Callable:
    """PureJaxRL-style `train(config, key[, task]) -> (TrainState, metrics [num_updates])`.
    Pure and jittable; `jax.vmap` it over stacked configs/keys (and `env.task_params()`
    pytrees) for grids."""
    learner = make_learner(env, config)

    def train(cfg: PPOConfig, key: jax.Array, task=None):
        return learner.updates(cfg, learner.init(cfg, key, task), config.num_updates, task=task)

    return train


def train(env: envs_lib.MjxTask, config: PPOConfig, key: jax.Array):
    """Train one config as one compiled program. Returns (TrainState, metrics [num_updates])."""
    config.validate()
    return jax.jit(make_train(env, config))(config, key)


if __name__ == "__main__":
    from ppo_mjx import cli

    cli.command(cli.train_main)

"""Brax's own PPO (`brax.training.agents.ppo.train`) driving our MJX tasks, as the baseline.

Compatibility shim (benchmark only, not the library): Brax 0.14 calls
`jax.device_put_replicated`, which current JAX removed. We supply an equivalent that
stacks one copy per device along a new leading axis and shards it over those devices,
which is what `pmap` expects. The mesh axis must carry Brax's pmap axis name: pmap's
outputs are sharded over a mesh axis of that name, and an input sharded over any other
name makes Brax's training epoch compile a second time on its next call (before this was
found, that second compile was counted in Brax's measured speed).
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

BRAX_PMAP_AXIS = "i"  # brax.training.agents.ppo.train._PMAP_AXIS_NAME


def _device_put_replicated(x, devices):
    mesh = jax.sharding.Mesh(np.array(devices), (BRAX_PMAP_AXIS,))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BRAX_PMAP_AXIS))
    return jax.tree.map(lambda a: jax.device_put(jnp.stack([a] * len(devices)), sharding), x)


def install_shim() -> None:
    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = _device_put_replicated


def brax_train(env, config, num_timesteps: int, num_evals: int = 5, seed: int = 0, eval_envs: int = 128, report=None):
    """Train with Brax PPO under hyperparameters matched to our PPOConfig.

    Mapping: num_envs = num_envs, unroll_length = rollout_length, num_minibatches =
    num_minibatches, batch_size = num_envs / num_minibatches (so one update consumes one
    unroll of every env, num_envs * rollout_length steps, as ours), num_updates_per_batch
    = num_epochs, networks = the same hidden sizes and activation, clipping, GAE lambda,
    discount, lr, entropy, value coefficient, grad-norm clip and observation normalisation.
    Returns {"times": [s since start per eval], "steps": [...], "returns": [...],
    "train_sps": [Brax's own training/sps per epoch], "wall_s": total}; `report(step, seconds,
    return)`, if given, is called at each evaluation.
    """
    install_shim()
    import flax.linen as nn
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    activation = {"elu": nn.elu, "tanh": nn.tanh, "relu": nn.relu, "silu": nn.silu}[config.activation]
    factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(config.policy_hidden),
        value_hidden_layer_sizes=tuple(config.value_hidden),
        activation=activation,
    )
    log = {"times": [], "steps": [], "returns": [], "train_sps": []}
    t0 = time.time()

    def progress(step, metrics):
        log["times"].append(time.time() - t0)
        log["steps"].append(int(step))
        log["returns"].append(float(metrics.get("eval/episode_reward", np.nan)))
        if "training/sps" in metrics:
            log["train_sps"].append(float(metrics["training/sps"]))
        if report:
            report(log["steps"][-1], log["times"][-1], log["returns"][-1])

    ppo.train(
        environment=env,
        num_timesteps=num_timesteps,
        episode_length=env.episode_length,
        num_envs=config.num_envs,
        unroll_length=config.rollout_length,
        batch_size=config.num_envs // config.num_minibatches,
        num_minibatches=config.num_minibatches,
        num_updates_per_batch=config.num_epochs,
        learning_rate=float(config.learning_rate),
        entropy_cost=float(config.entropy_coef),
        discounting=float(config.gamma),
        gae_lambda=float(config.gae_lambda),
        clipping_epsilon=float(config.clip_ratio),
        vf_loss_coefficient=float(config.value_coef),
        max_grad_norm=float(config.max_grad_norm) or None,
        normalize_observations=bool(config.normalize_obs),
        reward_scaling=float(config.reward_scale),
        network_factory=factory,
        seed=seed,
        num_evals=num_evals,
        num_eval_envs=eval_envs,
        progress_fn=progress,
    )
    log["wall_s"] = time.time() - t0
    return log

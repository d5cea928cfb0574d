"""Learning-rate schedules, all traceable so the schedule choice can be vmapped."""

from __future__ import annotations

import jax.numpy as jnp

from ppo_mjx.config import SCHEDULES

KL_FACTOR = 2.0
LR_FACTOR = 1.5


def kl_adaptive(lr, kl, kl_target, min_lr, max_lr):
    """skrl's KLAdaptiveLR: lr / 1.5 if kl > 2 target, lr * 1.5 if kl < target / 2, clamped."""
    lr = jnp.where(kl > kl_target * KL_FACTOR, lr / LR_FACTOR, lr)
    lr = jnp.where(kl < kl_target / KL_FACTOR, lr * LR_FACTOR, lr)
    return jnp.clip(lr, min_lr, max_lr)


def linear(lr0, update, num_updates):
    """Anneal from lr0 at update 0 to lr0 / num_updates at the last update."""
    return lr0 * (1.0 - update / num_updates)


def lr_for_update(config, lr, update, num_updates):
    """Learning rate at the start of `update`; the KL-adaptive one carries `lr` over."""
    return jnp.select(
        [config.lr_schedule == SCHEDULES["linear"], config.lr_schedule == SCHEDULES["kl_adaptive"]],
        [linear(config.learning_rate, update, num_updates), lr],
        config.learning_rate,
    )


def lr_after_epoch(config, lr, epoch_kl):
    """Per-epoch rule: only the KL-adaptive schedule changes lr between epochs."""
    adapted = kl_adaptive(lr, epoch_kl, config.kl_target, config.min_lr, config.max_lr)
    return jnp.where(config.lr_schedule == SCHEDULES["kl_adaptive"], adapted, lr)

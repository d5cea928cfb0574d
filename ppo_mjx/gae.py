"""Generalized Advantage Estimation (the report's Algorithm 1, with the standard sign)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def gae(rewards, dones, values, last_value, gamma, lam):
    """Returns and normalised advantages of a time-major rollout.

    rewards, dones, values: [T, N] (dones is 1.0 where the episode ended at step t,
    so V(s_{t+1}) belongs to a new episode and is not bootstrapped).
    last_value: [N], V of the state after the last step.
    Recursion, backwards over t: a = r_t - V_t + gamma (1 - d_t) (V'_t + lam a),
    with V'_t = V_{t+1} (V'_{T-1} = last_value).
    Returns (returns [T, N] = A + V, advantages [T, N] = (A - mean) / (std + 1e-8)).
    """
    next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
    not_done = 1.0 - dones

    def backward(a, xs):
        r, v, v_next, nd = xs
        a = r - v + gamma * nd * (v_next + lam * a)
        return a, a

    _, adv = jax.lax.scan(backward, jnp.zeros_like(last_value), (rewards, values, next_values, not_done), reverse=True)
    returns = adv + values
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    return returns, adv

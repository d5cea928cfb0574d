import jax.numpy as jnp
import numpy as np
import pytest

from ppo_mjx import losses, networks


def test_policy_loss_clips_ratio_in_the_direction_of_the_advantage():
    log_ratio = jnp.log(jnp.array([1.5, 0.5, 1.5, 0.5]))
    adv = jnp.array([1.0, 1.0, -1.0, -1.0])
    # min(A r, A clip(r, 0.8, 1.2)) per sample: [1.2, 0.5, -1.5, -0.8]
    expected = -np.mean([1.2, 0.5, -1.5, -0.8])
    assert float(losses.policy_loss(log_ratio, adv, 0.2)) == pytest.approx(expected, rel=1e-6)


def test_value_loss_clips_prediction_around_old_value():
    pred = jnp.array([2.0, -1.0, 0.05])
    old = jnp.array([0.0, 0.0, 0.0])
    ret = jnp.array([1.0, 1.0, 1.0])
    # clipped predictions with beta 0.2: [0.2, -0.2, 0.05]
    expected = np.mean([(1 - 0.2) ** 2, (1 + 0.2) ** 2, (1 - 0.05) ** 2])
    assert float(losses.value_loss(pred, old, ret, 0.2)) == pytest.approx(expected, rel=1e-6)
    unclipped = np.mean([(1 - 2.0) ** 2, (1 + 1.0) ** 2, (1 - 0.05) ** 2])
    assert float(losses.value_loss(pred, old, ret, 0.0)) == pytest.approx(unclipped, rel=1e-6)


def test_approx_kl_formula():
    r = jnp.array([0.1, -0.2, 0.0])
    expected = np.mean(np.exp([0.1, -0.2, 0.0]) - 1 - np.array([0.1, -0.2, 0.0]))
    assert float(losses.approx_kl(r)) == pytest.approx(expected, rel=1e-4)
    assert float(losses.approx_kl(jnp.zeros(4))) == 0.0


def test_gaussian_log_prob_and_entropy_match_scipy_formulas():
    mean, log_std, a = jnp.array([0.5, -1.0]), jnp.log(jnp.array([0.3, 2.0])), jnp.array([0.2, 1.0])
    std = np.array([0.3, 2.0])
    expected = np.sum(
        -0.5 * ((np.array([0.2, 1.0]) - np.array([0.5, -1.0])) / std) ** 2 - np.log(std * np.sqrt(2 * np.pi))
    )
    assert float(networks.log_prob(mean, log_std, a)) == pytest.approx(expected, rel=1e-6)
    assert float(networks.entropy(log_std)) == pytest.approx(np.sum(0.5 * np.log(2 * np.pi * np.e * std**2)), rel=1e-6)

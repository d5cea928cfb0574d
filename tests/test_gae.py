import numpy as np
import pytest

from ppo_mjx.gae import gae


def reference_gae(r, d, v, last_v, gamma, lam):
    """Plain-Python loop of the report's Algorithm 1 (standard sign)."""
    T, N = r.shape
    adv = np.zeros_like(r)
    for n in range(N):
        a = 0.0
        for i in reversed(range(T)):
            v_next = last_v[n] if i == T - 1 else v[i + 1, n]
            a = r[i, n] - v[i, n] + gamma * (1 - d[i, n]) * (v_next + lam * a)
            adv[i, n] = a
    return adv + v, adv


def test_gae_hand_computed_with_done_and_last_value():
    # T=3, N=1; episode ends at t=1, so t=1 does not bootstrap from V_2.
    r = np.array([[1.0], [2.0], [3.0]])
    d = np.array([[0.0], [1.0], [0.0]])
    v = np.array([[0.5], [1.0], [1.5]])
    last_v = np.array([2.0])
    gamma, lam = 0.9, 0.8
    # by hand, backwards:
    a2 = 3.0 - 1.5 + 0.9 * 1 * (2.0 + 0.8 * 0.0)  # 3.3
    a1 = 2.0 - 1.0 + 0.9 * 0 * (1.5 + 0.8 * a2)  # 1.0
    a0 = 1.0 - 0.5 + 0.9 * 1 * (1.0 + 0.8 * a1)  # 2.12
    raw = np.array([a0, a1, a2])
    assert raw == pytest.approx([2.12, 1.0, 3.3])
    returns, adv = gae(r, d, v, last_v, gamma, lam)
    np.testing.assert_allclose(np.asarray(returns)[:, 0], raw + v[:, 0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(adv)[:, 0], (raw - raw.mean()) / (raw.std() + 1e-8), rtol=1e-5, atol=1e-6)


def test_gae_matches_loop_reference_on_random_batch():
    rng = np.random.default_rng(0)
    T, N = 17, 5
    r, v = rng.normal(size=(T, N)), rng.normal(size=(T, N))
    d = (rng.random((T, N)) < 0.2).astype(float)
    last_v = rng.normal(size=N)
    ref_ret, ref_adv = reference_gae(r, d, v, last_v, 0.97, 0.93)
    returns, adv = gae(r, d, v, last_v, 0.97, 0.93)
    np.testing.assert_allclose(np.asarray(returns), ref_ret, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(
        np.asarray(adv), (ref_adv - ref_adv.mean()) / (ref_adv.std() + 1e-8), rtol=1e-4, atol=1e-5
    )

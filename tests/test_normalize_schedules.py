import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ppo_mjx import normalize, schedules
from ppo_mjx.config import PPOConfig, SCHEDULES


def test_running_stats_match_numpy_over_all_batches():
    rng = np.random.default_rng(1)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (7, 50, 1, 13)]
    stats = normalize.init(4)
    for b in batches:
        stats = normalize.update(stats, jnp.asarray(b))
    data = np.concatenate(batches)
    np.testing.assert_allclose(np.asarray(stats.mean), data.mean(0), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(stats.var), data.var(0), rtol=1e-4)
    x = data[:5]
    expected = np.clip((x - data.mean(0)) / np.sqrt(data.var(0) + 1e-8), -5, 5)
    np.testing.assert_allclose(np.asarray(normalize.normalize(stats, x)), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(normalize.normalize(stats, x, False)), x)
    np.testing.assert_allclose(np.asarray(normalize.denormalize(stats, normalize.normalize(stats, x))), x, rtol=1e-4)


def test_the_clip_of_normalised_values_is_traced_and_0_turns_it_off():
    stats = normalize.RunningStats(jnp.array([1.0]), jnp.array([4.0]), jnp.asarray(10.0))  # mean 1, sd 2
    x = jnp.array([[-30.0], [3.0], [41.0]])  # -15.5, 1, 20 sd from the mean
    by_hand = np.array([[-15.5], [1.0], [20.0]])
    scale = jax.jit(lambda clip: normalize.normalize(stats, x, True, clip))
    np.testing.assert_allclose(scale(jnp.asarray(5.0)), np.clip(by_hand, -5, 5), rtol=1e-6)
    np.testing.assert_allclose(scale(jnp.asarray(0.0)), by_hand, rtol=1e-6)  # the same program: clip is traced
    np.testing.assert_allclose(normalize.normalize(stats, x), np.clip(by_hand, -5, 5), rtol=1e-6)  # default: skrl's 5
    with pytest.raises(ValueError, match="value_target_clip"):
        PPOConfig(value_target_clip=-1.0).validate()


def test_kl_adaptive_rule():
    kw = dict(kl_target=0.01, min_lr=1e-5, max_lr=1e-2)
    assert float(schedules.kl_adaptive(1e-3, 0.03, **kw)) == pytest.approx(1e-3 / 1.5)
    assert float(schedules.kl_adaptive(1e-3, 0.001, **kw)) == pytest.approx(1e-3 * 1.5)
    assert float(schedules.kl_adaptive(1e-3, 0.01, **kw)) == pytest.approx(1e-3)
    assert float(schedules.kl_adaptive(1e-2, 0.0, **kw)) == pytest.approx(1e-2)  # clamped at max_lr
    assert float(schedules.kl_adaptive(1e-5, 1.0, **kw)) == pytest.approx(1e-5)  # clamped at min_lr


def test_schedule_selection_is_traced():
    base = PPOConfig(learning_rate=1e-3)
    const = base.replace(lr_schedule=jnp.asarray(SCHEDULES["constant"]))
    linear = base.replace(lr_schedule=jnp.asarray(SCHEDULES["linear"]))
    adaptive = base.replace(lr_schedule=jnp.asarray(SCHEDULES["kl_adaptive"]))
    assert float(schedules.lr_for_update(const, 5e-4, 5, 10)) == pytest.approx(1e-3)
    assert float(schedules.lr_for_update(linear, 5e-4, 5, 10)) == pytest.approx(5e-4)
    assert float(schedules.lr_for_update(adaptive, 7e-4, 5, 10)) == pytest.approx(7e-4)
    # between epochs only the adaptive schedule moves
    assert float(schedules.lr_after_epoch(const, 1e-3, 1.0)) == pytest.approx(1e-3)
    assert float(schedules.lr_after_epoch(adaptive, 1e-3, 1.0)) == pytest.approx(1e-3 / 1.5)
    # the choice is a traced value: one vmapped program serves all three
    chosen = jax.jit(jax.vmap(lambda s: schedules.lr_for_update(base.replace(lr_schedule=s), 7e-4, 5, 10)))(
        jnp.array([SCHEDULES["constant"], SCHEDULES["linear"], SCHEDULES["kl_adaptive"]])
    )
    np.testing.assert_allclose(np.asarray(chosen), [1e-3, 5e-4, 7e-4], rtol=1e-6)

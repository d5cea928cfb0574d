import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.pendulum import GRAVITY, LENGTH, TORQUE_LIMIT


def crafted(env, theta, theta_dot=0.0, mass=0.1):
    params = {"mass": jnp.asarray(mass)}
    state = env.reset(jax.random.PRNGKey(0))
    data = state.pipeline_state.replace(qpos=jnp.array([theta]), qvel=jnp.array([theta_dot]))
    state.info["params"] = params
    return state.replace(pipeline_state=data)


def test_registry_lists_names_for_unknown_env():
    with pytest.raises(ValueError, match=r"unknown env 'nope'.*pendulum"):
        envs.make("nope")
    with pytest.raises(ValueError, match="unknown option"):
        envs.make("pendulum", masss=1.0)


def test_gravity_and_torque_follow_the_mass():
    env = envs.make("pendulum")
    step = jax.jit(env.step)
    # Horizontal, at rest, no torque: theta_ddot = -g/l (mass-independent).
    for mass in (0.1, 1.0):
        s = step(crafted(env, np.pi / 2, mass=mass), jnp.zeros(1))
        assert float(s.pipeline_state.qvel[0]) == pytest.approx(-GRAVITY / LENGTH * env.dt, rel=0.03)
    # Hanging, full torque: theta_ddot = tau / I with I = m l^2 (point bob) -> 10x slower at 10x mass.
    w = [float(step(crafted(env, 0.0, mass=m), jnp.ones(1)).pipeline_state.qvel[0]) for m in (0.1, 1.0)]
    for m, wm in zip((0.1, 1.0), w):
        assert wm == pytest.approx(TORQUE_LIMIT / (m * LENGTH**2) * env.dt, rel=0.05)


def test_lift_threshold_documented_in_physics():
    # Holding the bob horizontal needs m g l: possible for 0.1 kg, impossible for 1.0 kg.
    env = envs.make("pendulum")
    step = jax.jit(env.step)
    light = step(crafted(env, np.pi / 2, mass=0.1), jnp.ones(1))
    heavy = step(crafted(env, np.pi / 2, mass=1.0), jnp.ones(1))
    assert float(light.pipeline_state.qvel[0]) > 0  # lifts against gravity
    assert float(heavy.pipeline_state.qvel[0]) < 0  # falls despite full torque


def test_reward_terms_at_crafted_states():
    env = envs.make("pendulum")
    data = crafted(env, np.pi / 2, 4.43).pipeline_state
    terms = env.reward_terms(data, jnp.asarray(2.0))
    assert float(terms["height"]) == pytest.approx(0.5, abs=1e-6)
    assert float(terms["swing_speed"]) == pytest.approx(0.5, rel=1e-3)
    assert float(terms["over_top"]) == 0.0
    top = env.reward_terms(crafted(env, np.pi + 0.01).pipeline_state, jnp.asarray(2.0))
    assert float(top["over_top"]) == pytest.approx((20.0 - 2.0) / env.dt)
    r = env.reward(top, scale=env.dt)
    expected = env.dt * (1.0 * float(top["height"]) + 0.1 * float(top["swing_speed"])) + 1.5 * 18.0
    assert float(r) == pytest.approx(expected, rel=1e-5)


def test_passing_the_top_terminates_with_success_and_reset_time():
    env = envs.make("pendulum")
    s = crafted(env, np.pi - 0.02, 2.0)
    s = jax.jit(env.step)(s, jnp.zeros(1))
    assert float(s.done) == 1.0 and float(s.metrics["success"]) == 1.0
    assert float(s.metrics["reset_time_s"]) == pytest.approx(env.dt)


def test_wrapper_time_limit_autoreset_and_resampled_masses():
    env = envs.make("pendulum", mass=(0.1, 1.0), observe_params=True, episode_seconds=0.5)
    w = envs.wrap(env, 16)
    s = jax.jit(w.reset)(jax.random.PRNGKey(3))
    m0 = np.asarray(s.info["params"]["mass"])
    assert len(np.unique(m0)) == 16 and m0.min() >= 0.1 and m0.max() <= 1.0
    # the observed mass (normalised by the nominal range 0.1-1.0) equals the model's
    obs_mass = (np.asarray(s.obs[:, -1]) + 1) / 2 * 0.9 + 0.1
    np.testing.assert_allclose(obs_mass, m0, rtol=1e-5)
    bob = env.mj_model.body("bob").id
    model_mass = jax.vmap(lambda p: env.model_for(p).body_mass[bob])(s.info["params"])
    np.testing.assert_allclose(np.asarray(model_mass), m0, rtol=1e-6)
    step = jax.jit(w.step)
    for _ in range(env.episode_length):  # zero torque: nobody reaches the top
        s = step(s, jnp.zeros((16, 1)))
    assert np.all(np.asarray(s.done) == 1) and np.all(np.asarray(s.info["truncation"]) == 1)
    assert np.all(np.asarray(s.info["steps"]) == 0)
    m1 = np.asarray(s.info["params"]["mass"])
    assert np.all(m1 != m0)  # fresh parameters for the new episodes
    np.testing.assert_allclose(np.asarray(s.info["episode"]["length"]), env.episode_length)


def test_brax_wrappers_drive_the_env():
    from brax.envs.wrappers import training

    task = envs.make("pendulum")
    env = training.wrap(task, episode_length=20)
    keys, action = jax.random.split(jax.random.PRNGKey(0), 4), jnp.ones((4, 1))
    s = jax.jit(env.step)(jax.jit(env.reset)(keys), action)
    # Brax's vmap / episode / auto-reset wrappers step exactly our task, one env at a time.
    own = jax.jit(jax.vmap(task.step))(jax.jit(jax.vmap(task.reset))(keys), action)
    assert s.obs.shape == (4, 3)
    np.testing.assert_allclose(np.asarray(s.obs), np.asarray(own.obs), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.asarray(s.reward), np.asarray(own.reward), rtol=1e-6, atol=1e-7)
    assert np.all(np.asarray(s.reward) != 0) and not np.any(np.asarray(s.done))

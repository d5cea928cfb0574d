"""Biped walker: spaces, fall detection, parameter randomisation, leg scaling, NaN-freedom.

Two rollouts are compiled once per module (each ~10-20 s on a 2-core CPU):
* 8 envs through the auto-reset wrapper with torso_mass in (5, 15), observe_params and
  fall detection on; envs 0-3 get zero torques (they collapse and auto-reset), envs 4-7
  uniform random actions.
* 2 raw envs with fall detection off: zero torques and random actions.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

import envs

T = 500  # control steps = 12.5 s
N_ZERO = 4  # wrapped envs 0..3 get zero actions, the rest random ones
_MODEL = envs.make("biped").mj_model
HEAD, TORSO, FOOT = _MODEL.geom("head").id, _MODEL.body("torso").id, _MODEL.geom("foot_r").id
LEGS = np.array([_MODEL.geom(n).id for n in ("thigh_r", "shin_r", "thigh_l", "shin_l")])
# Splits: right hip full forward, left hip full back, knees and ankles relaxed.
SPLITS = np.array([1.0, 0.0, 0.0, -1.0, 0.0, 0.0])


def _actions(key, shape, n_zero):
    """Actions [T, B, 6]: zero for the first n_zero envs, uniform in [-1, 1] for the rest."""
    acts = jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)
    return acts.at[:, :n_zero].set(0.0)


def _lowest_points(data):
    """Lowest z of each thigh/shin capsule [..., 4]: centre - |axis_z| * half length - radius."""
    size = jnp.asarray(_MODEL.geom_size[LEGS])
    axis_z = data.geom_xmat[..., LEGS, 2, 2]
    return data.geom_xpos[..., LEGS, 2] - jnp.abs(axis_z) * size[:, 1] - size[:, 0]


def _rollout(reset, step):
    """Jitted (key, actions [T, B, 6]) -> (first state, per-step outputs stacked on axis 0)."""

    @jax.jit
    def run(key, actions):
        def body(s, a):
            s = step(s, a)
            out = {
                "done": s.done,
                "reward": s.reward,
                "obs": s.obs,
                "head": s.pipeline_state.geom_xpos[:, HEAD, 2],
                "fell": s.metrics["fell"],
                "leg_low": _lowest_points(s.pipeline_state),
                "info": {k: s.info[k] for k in ("params", "episode")} if "episode" in s.info else {},
            }
            return s, out

        state0 = reset(key)
        return state0, jax.lax.scan(body, state0, actions)[1]

    return run


@pytest.fixture(scope="module")
def wrapped():
    env = envs.make("biped", torso_mass=(5.0, 15.0), observe_params=True)
    benv = envs.wrap(env, 8)
    run = _rollout(benv.reset, benv.step)
    state0, out = run(jax.random.key(0), _actions(jax.random.key(1), (T, 8, 6), N_ZERO))
    return env, state0, jax.tree.map(np.asarray, out)


@pytest.fixture(scope="module")
def no_fall():
    env = envs.make("biped", fall_detection=False)
    run = _rollout(lambda k: jax.vmap(env.reset)(jax.random.split(k, 3)), jax.vmap(env.step))
    actions = _actions(jax.random.key(3), (T, 3, 6), 1).at[:, 2].set(SPLITS)  # zero, random, splits
    _, out = run(jax.random.key(2), actions)
    return env, jax.tree.map(np.asarray, out)


def test_spaces_and_options():
    env = envs.make("biped")
    assert env.action_size == 6
    assert env.observation_size == 17
    assert envs.make("biped", observe_params=True).observation_size == 19
    assert env.dt == pytest.approx(0.025) and env.episode_length == 800
    opts = envs.make("biped", fall_detection=False, fall_height_fraction=0.4, torso_mass=(5, 15)).options()
    assert opts["fall_detection"] is False and opts["fall_height_fraction"] == 0.4
    assert envs.make("biped", **opts).options() == opts


def test_standing_not_done_then_collapse_detected(wrapped):
    env, _, out = wrapped
    zero = slice(0, N_ZERO)
    # Right after reset, 10 steps (0.25 s) of zero torques: still standing.
    assert not out["done"][:10, zero].any()
    assert (out["head"][:10, zero] > 0.95 * env.standing_head_height(1.0)).all()
    # Limp, every zero-torque env collapses and is ended by fall detection (not the
    # 20 s time limit), with `fell` in the finished episode's metrics.
    done = out["done"][:, zero] > 0
    assert done.any(axis=0).all()
    assert (out["info"]["episode"]["fell"][:, zero][done] == 1.0).all()
    assert (out["info"]["episode"]["length"][:, zero][done] < env.episode_length).all()
    assert (out["info"]["episode"]["time_upright"][:, zero][done] > 0.2).all()


def test_no_fall_detection_never_done(no_fall):
    env, out = no_fall
    assert not out["done"].any()
    # The limp biped (env 0) lies on the floor: fell, but the episode goes on.
    assert out["fell"][-1, 0] == 1.0
    assert (out["head"][-50:, 0] < 0.5 * env.standing_head_height(1.0)).all()


def test_random_actions_finite(wrapped, no_fall):
    for out in (wrapped[2], no_fall[1]):
        assert np.isfinite(out["obs"]).all() and np.isfinite(out["reward"]).all()
        assert np.isfinite(out["head"]).all()


def test_torso_mass_randomised_and_resampled(wrapped):
    _, state0, out = wrapped
    mass0 = np.asarray(state0.info["params"]["torso_mass"])
    assert len(np.unique(mass0)) == 8 and ((mass0 >= 5.0) & (mass0 <= 15.0)).all()
    mass = out["info"]["params"]["torso_mass"]  # [T, 8], after each step's auto-reset
    before = np.concatenate([mass0[None], mass[:-1]])
    done = out["done"] > 0
    assert done[:, :N_ZERO].any()
    assert (mass[done] != before[done]).all()  # a reset env draws a new mass
    assert (mass[~done] == before[~done]).all()  # a running env keeps its mass
    assert ((mass >= 5.0) & (mass <= 15.0)).all()


def test_observed_mass_matches_model(wrapped):
    env, state0, out = wrapped
    lo, hi = env.PARAMS["torso_mass"].nominal
    shown = lo + (out["obs"][..., -2] + 1.0) / 2.0 * (hi - lo)
    np.testing.assert_allclose(shown, out["info"]["params"]["torso_mass"], rtol=1e-5)
    np.testing.assert_allclose(out["obs"][..., -1], 0.0, atol=1e-6)  # leg_length 1.0, mid-nominal
    params = jax.tree.map(lambda x: x[3], state0.info["params"])
    model = env.model_for(params)
    assert float(model.body_mass[TORSO]) == pytest.approx(float(params["torso_mass"]))
    ratio = model.body_inertia[TORSO] / env.mjx_model.body_inertia[TORSO]
    np.testing.assert_allclose(ratio, float(params["torso_mass"]) / env.PARAMS["torso_mass"].default, rtol=1e-5)


def test_legs_do_not_pass_through_the_floor(no_fall):
    """Thighs and shins collide with the floor: collapsing, flailing or forcing the splits,
    no leg segment sinks more than 5 cm into it (soft contacts let it dip ~3 cm when it
    falls hard; without leg contacts the splits took a leg 42 cm under the floor, and a
    policy learned to 'walk' 11 m/s that way)."""
    _, out = no_fall
    lowest = out["leg_low"].min(axis=(0, 2))  # per env, over time and segments
    assert (lowest > -0.05).all(), lowest
    assert out["leg_low"][:, 2].min() < 0.1  # the splits really bring a leg down to the floor


def test_leg_length_scales_standing_height():
    env = envs.make("biped")
    scales = jnp.array([0.8, 1.0, 1.2])

    @jax.jit
    @jax.vmap
    def stand(scale):
        model = env.model_for({"torso_mass": jnp.asarray(10.0), "leg_length": scale})
        qpos = model.qpos0.at[1].set(env.standing_root_height(scale))
        data = mjx.forward(model, mjx.make_data(model).replace(qpos=qpos))
        return data.geom_xpos[HEAD, 2], data.geom_xpos[FOOT, 2], data._impl.contact.dist

    head, foot, dist = map(np.asarray, stand(scales))
    np.testing.assert_allclose(head, [env.standing_head_height(float(s)) for s in scales], atol=1e-5)
    np.testing.assert_allclose(head, 1.53 + 0.95 * (np.asarray(scales) - 1.0), atol=1e-5)
    assert head[0] < head[1] < head[2]
    # Feet rest on the floor at every leg length: ankle at the foot radius, foot
    # contacts at zero distance.
    np.testing.assert_allclose(foot, 0.06, atol=1e-5)
    assert (np.abs(dist).min(axis=-1) < 1e-5).all()


def test_render_draws_each_episode_with_its_own_leg_length():
    """Frames of a randomised biped are drawn with that episode's legs: the CPU model used
    for drawing gets the scaled capsules (XML half-lengths x leg_length), and the same
    pose drawn with other params gives other pixels."""
    import copy

    env = envs.make("biped", leg_length=(0.8, 1.2))
    model = copy.deepcopy(env.mj_model)
    env.write_params(model, {"torso_mass": 10.0, "leg_length": 1.2})
    legs = env._leg_geoms
    np.testing.assert_allclose(model.geom_size[legs, 1], 1.2 * env.mj_model.geom_size[legs, 1], rtol=1e-6)
    np.testing.assert_allclose(model.geom_pos[legs], 1.2 * env.mj_model.geom_pos[legs], rtol=1e-6, atol=1e-7)

    state = env.reset(jax.random.PRNGKey(0))
    long_legs = state.replace(info={**state.info, "params": {**state.info["params"], "leg_length": jnp.asarray(1.2)}})
    short_legs = state.replace(info={**state.info, "params": {**state.info["params"], "leg_length": jnp.asarray(0.8)}})
    traj = jax.tree.map(lambda *x: np.stack(x), long_legs, short_legs)  # one pose, two episodes' params
    frames = env.render(traj, height=48, width=48).astype(int)
    assert np.abs(frames[0] - frames[1]).sum() > 0

"""The biped's gait terms and metrics (issue 44), each by hand on crafted states: a torso tilted
by a known angle, known torques and joint speeds, contact forces against MuJoCo's own (mj_contactForce), and
known foot-contact sequences."""

import jax
import jax.numpy as jnp
import numpy as np
import mujoco
import pytest
from mujoco import mjx

import envs
from envs.biped import GAIT_METRICS
from ppo_mjx import presets

TASK = envs.make("biped")
DT = TASK.dt


def _ground(cop, lo, hi, feet=(1.0, 1.0), total=100.0):
    return {
        "cop": jnp.float32(cop),
        "support": jnp.array([lo, hi], jnp.float32),
        "feet": jnp.array(feet, jnp.float32),
        "total": jnp.float32(total),
    }


def _terms(
    ground=None, speed=1.0, pitch=0.0, torque=np.zeros(6), joint_speed=np.zeros(6), air_time=(0.0, 0.0), task=TASK
):
    terms, touchdown, air = task.gait_terms(
        ground or _ground(0.1, 0.0, 0.2),
        jnp.float32(speed),
        jnp.float32(pitch),
        jnp.asarray(torque, jnp.float32),
        jnp.asarray(joint_speed, jnp.float32),
        jnp.asarray(air_time, jnp.float32),
    )
    return {k: float(v) for k, v in terms.items()}, np.asarray(touchdown), np.asarray(air)


def test_torso_upright_is_the_cosine_of_a_known_tilt():
    for angle in (0.0, np.pi / 3, -np.pi / 4, np.pi):
        assert _terms(pitch=angle)[0]["torso_upright"] == pytest.approx(np.cos(angle), abs=1e-6)


def test_mechanical_power_of_known_torques_and_joint_speeds():
    torque = np.array([10.0, -20.0, 0.0, 60.0, 0.0, 5.0])
    joint_speed = np.array([2.0, 1.0, 7.0, -0.5, 3.0, 0.0])
    # |10*2| + |-20*1| + 0 + |60*-0.5| + 0 + 0 = 70 W
    assert _terms(torque=torque, joint_speed=joint_speed)[0]["mechanical_power"] == pytest.approx(70.0)


def test_speed_in_band_is_one_inside_and_falls_linearly_outside():
    task = envs.make("biped", target_speed_low=1.0, target_speed_high=2.0, speed_margin=0.5)
    for speed, expected in ((1.0, 1.0), (1.5, 1.0), (2.0, 1.0), (2.25, 0.5), (0.9, 0.8), (3.0, 0.0), (-1.0, 0.0)):
        assert _terms(speed=speed, task=task)[0]["speed_in_band"] == pytest.approx(expected, abs=1e-6), speed


def test_cop_centered_by_hand():
    # support interval [0, 0.2]: centre 0.1, half width 0.1
    for cop, expected in ((0.1, 1.0), (0.15, 0.5), (0.0, 0.0), (0.25, 0.0)):
        assert _terms(_ground(cop, 0.0, 0.2))[0]["cop_centered"] == pytest.approx(expected, abs=1e-6), cop
    assert _terms(_ground(0.1, 0.0, 0.2, feet=(0.0, 0.0), total=0.0))[0]["cop_centered"] == 0.0  # in flight
    assert _terms(_ground(0.1, 0.0, 0.2, feet=(0.0, 0.0), total=50.0))[0]["cop_centered"] == 0.0  # knees, no foot


def test_foot_air_time_pays_at_touchdown_the_time_in_the_air_minus_the_target():
    task = envs.make("biped", air_time_target=0.3)
    # the right foot lands after 0.5 s in the air; the left one stayed on the floor
    terms, touchdown, air = _terms(_ground(0.1, 0.0, 0.2, feet=(1.0, 1.0)), air_time=(0.5, 0.0), task=task)
    assert touchdown.tolist() == [1.0, 0.0]
    assert terms["foot_air_time"] == pytest.approx(0.5 + DT - 0.3, abs=1e-6)
    assert air.tolist() == [0.0, 0.0]
    # the right foot still in the air: no pay yet, its air time grows by one control step
    terms, touchdown, air = _terms(_ground(0.1, 0.0, 0.2, feet=(0.0, 1.0)), air_time=(0.2, 0.0), task=task)
    assert terms["foot_air_time"] == 0.0 and touchdown.tolist() == [0.0, 0.0]
    assert air == pytest.approx([0.2 + DT, 0.0])


def _standing(height_offset=0.0, left_hip=0.0, left_knee=0.0):
    """The default biped standing straight (qvel 0), raised by `height_offset` (m), its left
    leg bent by `left_hip`, `left_knee` (rad): `ground_contacts` after mjx.forward, and MuJoCo's
    own reference (mj_forward, mj_contactForce): (total normal force N, its weighted mean x)."""
    m = TASK.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[1] = float(TASK.standing_root_height(1.0)) + height_offset
    d.qpos[m.jnt_qposadr[m.joint("hip_l").id]] = left_hip
    d.qpos[m.jnt_qposadr[m.joint("knee_l").id]] = left_knee
    mujoco.mj_forward(m, d)
    force, normals, xs = np.zeros(6), [], []
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        normals.append(force[0])
        xs.append(d.contact[i].pos[0])
    total = float(np.sum(normals))
    reference = (total, float(np.dot(normals, xs) / total) if total > 0 else 0.0)
    data = mjx.make_data(TASK.mjx_model).replace(qpos=jnp.asarray(d.qpos), qvel=jnp.zeros(m.nv))
    data = jax.jit(mjx.forward)(TASK.mjx_model, data)
    return jax.jit(TASK.ground_contacts)(TASK.mjx_model, data), reference


def test_ground_contacts_of_known_stances():
    """Both feet pressed 1 mm into the floor, one foot lifted, held in the air: which feet are
    on the floor, and the total force and centre of pressure against MuJoCo's own contact
    forces (mj_contactForce on the C engine)."""
    feet_x = np.array([-0.05 - 0.06, 0.15 + 0.06])  # the foot capsules' ends, both feet at x = 0
    both, (total, cop) = _standing(-0.001)
    assert np.asarray(both["feet"]).tolist() == [1.0, 1.0]
    assert total > 100 and float(both["total"]) == pytest.approx(total, rel=1e-3)
    assert float(both["cop"]) == pytest.approx(cop, abs=1e-4)
    lo, hi = np.asarray(both["support"])
    assert feet_x[0] - 0.01 <= lo < hi <= feet_x[1] + 0.01 and lo <= float(both["cop"]) <= hi
    one, (total, cop) = _standing(-0.001, left_hip=1.0, left_knee=-1.5)  # the right foot carries
    assert np.asarray(one["feet"]).tolist() == [1.0, 0.0]
    assert float(one["total"]) == pytest.approx(total, rel=1e-3) and float(one["cop"]) == pytest.approx(cop, abs=1e-4)
    air, (total, _) = _standing(0.3)  # held 0.3 m above the floor: nothing touches
    assert total == 0.0 and np.asarray(air["feet"]).tolist() == [0.0, 0.0] and float(air["total"]) == 0.0
    assert float(air["cop"]) == 0.0 and np.asarray(air["support"]).tolist() == [0.0, 0.0]


def test_gait_metrics_of_a_known_contact_sequence():
    """Four control steps: both feet, right only, none (flight), left lands. Distance 0.4 m."""
    gait = TASK._gait_start(jnp.float32(0.0))
    sequence = [((1, 1), (0, 0), 0.0), ((1, 0), (0, 0), 0.1), ((0, 0), (0, 0), -0.1), ((0, 1), (0, 1), 0.2)]
    torque = jnp.full(6, 3.0)
    for feet, touchdown, pitch in sequence:
        gait, metrics = TASK.gait_metrics(
            gait,
            jnp.array(feet, jnp.float32),
            jnp.array(touchdown, jnp.float32),
            jnp.float32(pitch),
            torque,
            jnp.float32(0.4),
        )
    m = {k: float(v) for k, v in metrics.items()}
    t = 4 * DT
    assert m["mean_speed"] == pytest.approx(0.4 / t)
    assert (m["double_support"], m["single_support"], m["flight"]) == pytest.approx((0.25, 0.5, 0.25))
    assert m["cadence"] == pytest.approx(1 / t)
    assert m["stride_length"] == pytest.approx(0.4)  # one touchdown: at most one stride counted
    assert m["pitch_range"] == pytest.approx(0.3)
    assert m["torque_rms"] == pytest.approx(3.0)
    assert m["contact_symmetry"] == pytest.approx(1.0)  # each foot on the floor for 2 of the 4 steps
    assert set(GAIT_METRICS) <= set(m)


def test_gait_terms_are_off_by_default_and_the_gait_preset_weighs_them():
    defaults = TASK.reward_weights
    assert all(
        defaults[t] == 0.0
        for t in ("cop_centered", "mechanical_power", "torso_upright", "speed_in_band", "foot_air_time")
    )
    preset = presets.get("biped_gait")
    gait = envs.make("biped", **preset.env_options)
    assert gait.reward_weights["forward_velocity"] == 0.0 and gait.reward_weights["speed_in_band"] > 0
    for term in ("cop_centered", "mechanical_power", "torso_upright", "speed_in_band", "foot_air_time"):
        assert term in preset.description
    assert all(envs.get_class("biped").is_traced(o) for o in ("target_speed_low", "speed_margin", "air_time_target"))


def test_gait_options_refused_with_the_allowed_values():
    for kwargs, message in (
        ({"target_speed_low": 2.0, "target_speed_high": 1.0}, "target_speed_high"),
        ({"speed_margin": 0.0}, "speed_margin"),
        ({"air_time_target": float("nan")}, "air_time_target"),
    ):
        with pytest.raises(ValueError, match=message + ".*allowed"):
            envs.make("biped", **kwargs)


def test_a_rollout_reports_finite_gait_metrics():
    state = TASK.reset(jax.random.PRNGKey(0))
    step = jax.jit(TASK.step)
    keys = jax.random.split(jax.random.PRNGKey(1), 30)
    for k in keys:
        state = step(state, jax.random.uniform(k, (6,), minval=-1, maxval=1))
    assert all(np.isfinite(float(state.metrics[k])) for k in GAIT_METRICS)
    assert np.isfinite(float(state.reward))
    fractions = sum(float(state.metrics[k]) for k in ("flight", "single_support", "double_support"))
    assert fractions == pytest.approx(1.0, abs=1e-5)

"""Franka reach / lift: kinematics against DH, sampling ranges, reward terms, a scripted
grasp in MJX, and random-action stability through the batched wrapper (CPU; importing envs
sets the XLA flag that keeps MJX fast on the Panda's deep kinematic chain)."""

import copy
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import envs
from envs import franka
from ppo_mjx import runner
from tests.common import TINY

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

N_ENVS = 4
N_STEPS = 1000
DOWN = np.array([0.0, 0.0, 1.0, 0.0])  # roll 0, pitch pi, yaw 0: TCP z down, fingers close along y


def dh_chain(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flange and TCP transforms [4, 4] from the published modified-DH parameters."""

    def link(a, d, alpha, theta):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        return np.array(
            [
                [ct, -st, 0, a],
                [st * ca, ct * ca, -sa, -d * sa],
                [st * sa, ct * sa, ca, d * ca],
                [0, 0, 0, 1],
            ]
        )

    params = [
        (0, 0.333, 0),
        (0, 0, -np.pi / 2),
        (0, 0.316, np.pi / 2),
        (0.0825, 0, np.pi / 2),
        (-0.0825, 0.384, -np.pi / 2),
        (0, 0, np.pi / 2),
        (0.088, 0, np.pi / 2),
    ]
    T = np.eye(4)
    for (a, d, alpha), theta in zip(params, q):
        T = T @ link(a, d, alpha, theta)
    flange = T @ link(0, 0.107, 0, 0)
    hand = flange @ link(0, 0, 0, -np.pi / 4)
    return flange, hand @ link(0, 0.1034, 0, 0)


def ik(m: mujoco.MjModel, q: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Arm joints [7] putting the TCP exactly at pos [3] with hand orientation quat [4]."""
    q_arm, pos_err, orient_err = franka.solve_ik(m, q, pos, quat)
    assert pos_err < 1e-5 and orient_err < 1e-5
    return q_arm


def make_rollout(wrapped):
    """Jitted (state, actions [T, N, A]) -> (final state, per-step outputs stacked on T)."""

    @jax.jit
    def rollout(state, actions):
        def body(s, a):
            s = wrapped.step(s, a)
            out = {
                "obs": s.obs,
                "reward": s.reward,
                "done": s.done,
                "qpos": s.pipeline_state.qpos,
                "qvel": s.pipeline_state.qvel,
                "target_pos": s.info["target_pos"],
                "steps": s.info["steps"],
                "metrics": s.metrics,
            }
            return s, out

        return jax.lax.scan(body, state, actions)

    return rollout


@pytest.fixture(scope="module")
def reach():
    env = envs.make("franka_reach")
    wrapped = envs.wrap(env, N_ENVS)
    return env, wrapped, jax.jit(wrapped.reset), make_rollout(wrapped)


@pytest.fixture(scope="module")
def lift():
    env = envs.make("franka_lift")
    wrapped = envs.wrap(env, N_ENVS)
    return env, wrapped, jax.jit(wrapped.reset), make_rollout(wrapped)


# ------------------------------------------------------------------ model
@pytest.mark.parametrize("name", ["franka_reach", "franka_lift"])
def test_default_pose_matches_dh(name):
    env = envs.make(name)
    m = env.mj_model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    q = np.array([0, -0.569, 0, -2.810, 0, 3.037, 0.741])
    np.testing.assert_allclose(d.qpos[:9], np.r_[q, 0.04, 0.04])
    flange, tcp = dh_chain(q)
    np.testing.assert_allclose(d.site("flange").xpos, flange[:3, 3], atol=1e-3)
    np.testing.assert_allclose(d.site("tcp").xpos, tcp[:3, 3], atol=1e-3)
    np.testing.assert_allclose(d.body("hand").xmat.reshape(3, 3), tcp[:3, :3], atol=1e-3)
    # A second, non-default pose checks every joint axis.
    q2 = np.array([0.3, 0.4, -0.5, -1.5, 0.6, 1.7, -0.8])
    d.qpos[:7] = q2
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site("tcp").xpos, dh_chain(q2)[1][:3, 3], atol=1e-3)


def test_model_limits_and_contacts():
    m = envs.make("franka_lift").mj_model
    np.testing.assert_allclose(m.jnt_range[:7, 0], [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    np.testing.assert_allclose(m.jnt_range[:7, 1], [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_allclose(m.jnt_range[7:9], [[0, 0.04], [0, 0.04]])
    assert 16.5 < m.body_subtreemass[m.body("link1").id] < 17.2  # arm + hand, published masses
    # Only pad-cube, cube-table, palm/fingertip-table pairs can collide.
    from mujoco.mjx._src.collision_driver import geom_pairs

    names = {tuple(sorted((m.geom(g1).name, m.geom(g2).name))) for g1, g2, _ in geom_pairs(m)}
    assert names == {
        ("cube", "table"),
        ("cube", "left_pad"),
        ("cube", "right_pad"),
        ("palm", "table"),
        ("left_tip", "table"),
        ("right_tip", "table"),
    }
    primitives = {int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)}
    assert all(int(m.geom_type[g]) in primitives for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g])


# ------------------------------------------------- sampling and observations
def test_sampling_ranges():
    keys = jax.random.split(jax.random.key(0), 2000)
    reach = envs.make("franka_reach")
    pos, quat = jax.jit(jax.vmap(reach.sample_target))(keys)
    pos, quat = np.asarray(pos), np.asarray(quat)
    assert (pos >= np.array([0.35, -0.2, 0.15])).all() and (pos <= np.array([0.65, 0.2, 0.5])).all()
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)
    # roll 0, pitch pi: the target's z axis points straight down, its yaw spans [-pi, pi].
    z_axes = np.stack([_quat_to_mat(q).reshape(3, 3)[:, 2] for q in quat[:200]])
    np.testing.assert_allclose(z_axes, np.tile([0, 0, -1.0], (200, 1)), atol=1e-5)
    yaw = np.arctan2(-quat[:, 1], quat[:, 2]) * 2  # q = (0, -sin(yaw/2), cos(yaw/2), 0)
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    assert yaw.min() < -3.0 and yaw.max() > 3.0

    lift = envs.make("franka_lift")
    cube = np.asarray(jax.jit(jax.vmap(lift.sample_cube))(keys))
    assert (cube[:, :2] >= [0.4, -0.25]).all() and (cube[:, :2] <= [0.6, 0.25]).all()
    np.testing.assert_allclose(cube[:, 2], 0.025)
    goal = np.asarray(jax.jit(jax.vmap(lift.sample_target))(keys))
    assert (goal >= [0.4, -0.25, 0.25]).all() and (goal <= [0.6, 0.25, 0.5]).all()


def _quat_to_mat(q):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m


def test_sizes_reset_and_options():
    reach, lift = envs.make("franka_reach"), envs.make("franka_lift")
    assert (reach.observation_size, reach.action_size) == (28, 7)
    assert (lift.observation_size, lift.action_size) == (32, 8)
    assert reach.dt == pytest.approx(1 / 30) and reach.episode_length == 360
    assert lift.dt == pytest.approx(0.02) and lift.episode_length == 250
    states = jax.jit(jax.vmap(reach.reset))(jax.random.split(jax.random.key(1), 500))
    q = np.asarray(states.pipeline_state.qpos[:, :7])
    q0 = np.asarray(reach.mj_model.key("home").qpos[:7])
    lo, hi = reach.mj_model.jnt_range[:7].T
    assert (q >= lo - 1e-6).all() and (q <= hi + 1e-6).all()
    ratio = q[:, [1, 3, 5, 6]] / q0[[1, 3, 5, 6]]  # joints 4 and 6 may be clipped, never beyond
    assert ratio.min() >= 0.5 - 1e-6 and ratio.max() <= 1.5 + 1e-6 and ratio.max() - ratio.min() > 0.5
    np.testing.assert_array_equal(q[:, [0, 2, 4]], 0.0)  # zero default x scale
    rebuilt = envs.make("franka_reach", **envs.make("franka_reach", curriculum=True).options())
    assert rebuilt.curriculum and rebuilt.options()["curriculum"]


def test_observe_branch_appends_the_target_yaw_and_joint_7s_room():
    """observe_branch: observations [32], the first 28 the default ones; then sin and cos of the
    target yaw, from C MuJoCo's rotation matrix of the target quaternion (its x axis is
    (-cos yaw, -sin yaw, 0)), whatever the quaternion's sign (flipped here for yaws >= 0), and
    joint 7's distances to its stops from the model's joint range."""
    env = envs.make("franka_reach", observe_branch=True, target_quat_flip_yaw=0.0)
    plain = envs.make("franka_reach", target_quat_flip_yaw=0.0)
    assert env.observation_size == 32 and envs.make("franka_reach", **env.options()).observe_branch
    keys = jax.random.split(jax.random.key(7), 16)
    states = jax.device_get(jax.jit(jax.vmap(env.reset))(keys))
    np.testing.assert_allclose(states.obs[:, :28], jax.jit(jax.vmap(plain.reset))(keys).obs, atol=1e-6)
    low, high = env.mj_model.jnt_range[franka.ARM_DOF - 1]
    quats = np.asarray(states.info["target_quat"], np.float64)
    assert (states.obs[:, 28] > 0).any() and (states.obs[:, 28] < 0).any()  # sign-flipped and plain targets
    for obs, quat, q in zip(states.obs, quats, states.pipeline_state.qpos):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, quat)
        x_axis = mat.reshape(3, 3)[:, 0]
        np.testing.assert_allclose(obs[28:30], [-x_axis[1], -x_axis[0]], atol=1e-5)
        np.testing.assert_allclose(obs[30:32], [q[franka.ARM_DOF - 1] - low, high - q[franka.ARM_DOF - 1]], atol=1e-5)


def test_observe_pose_error_appends_the_tcp_pose_error():
    """observe_pose_error: observations [34], the first 28 the default ones (at reset), the last 6 the
    TCP's position error and the rotation vector hand -> target. At reset they equal C
    MuJoCo's (mj_kinematics, then mju_quat2Vel of target * hand^-1); after steps, the
    rotation vector of the state's hand quaternion, their norms the step's pos_error and
    orient_error metrics (the same stale kinematics). quat_error takes the short way
    whatever the quaternions' signs, and its norm is quat_angle."""
    env, plain = envs.make("franka_reach", observe_pose_error=True), envs.make("franka_reach")
    assert env.observation_size == 34 and envs.make("franka_reach", **env.options()).observe_pose_error
    keys = jax.random.split(jax.random.key(4), 3)
    actions = 0.3 * jax.random.normal(jax.random.key(5), (3, 3, 7))

    def run():  # [4, 3, ...]: reset, then 3 steps of fixed actions, for 3 envs
        def step(state, action):
            state = jax.vmap(env.step)(state, action)
            return state, state

        first = jax.vmap(env.reset)(keys)
        states = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, jax.lax.scan(step, first, actions)[1])
        return states.obs, states.pipeline_state.qpos, states.pipeline_state.xquat[..., env._hand, :], states.metrics

    with_error, qpos, hand_quat, metrics = jax.device_get(jax.jit(run)())
    np.testing.assert_allclose(with_error[0, :, :28], jax.jit(jax.vmap(plain.reset))(keys).obs, atol=1e-6)
    pos_error, rotvec = with_error[..., 28:31], with_error[..., 31:34]
    np.testing.assert_allclose(np.linalg.norm(pos_error[1:], axis=-1), metrics["pos_error"][1:], rtol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(rotvec[1:], axis=-1), metrics["orient_error"][1:], rtol=1e-4)
    m = env.mj_model
    d = mujoco.MjData(m)

    def c_rotvec(target_quat, hand):
        hand_inv, err, vel = np.zeros(4), np.zeros(4), np.zeros(3)
        mujoco.mju_negQuat(hand_inv, hand.astype(np.float64))
        mujoco.mju_mulQuat(err, target_quat.astype(np.float64), hand_inv)
        mujoco.mju_quat2Vel(vel, err, 1.0)
        return vel

    for i in range(3):
        d.qpos[:] = qpos[0, i]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(pos_error[0, i], with_error[0, i, 14:17] - d.site_xpos[env._tcp], atol=2e-5)
        np.testing.assert_allclose(rotvec[0, i], c_rotvec(with_error[0, i, 17:21], d.xquat[env._hand]), atol=2e-4)
        for t in range(1, 4):
            np.testing.assert_allclose(rotvec[t, i], c_rotvec(with_error[t, i, 17:21], hand_quat[t, i]), atol=2e-4)
    q, r = franka.quat_from_euler_xyz(0.0, jnp.pi, 0.4), franka.quat_from_euler_xyz(0.3, 2.5, -1.0)
    for a, b in [(-q, r), (q, -r), (-q, -r)]:
        np.testing.assert_allclose(franka.quat_error(a, b), franka.quat_error(q, r), atol=1e-6)
    assert float(jnp.linalg.norm(franka.quat_error(q, r))) == pytest.approx(float(franka.quat_angle(q, r)))
    np.testing.assert_allclose(franka.quat_error(q, q), 0.0, atol=1e-6)


# --------------------------------------------------------------- rewards
def test_reach_reward_terms():
    env = envs.make("franka_reach")
    target_q = franka.quat_from_euler_xyz(0.0, jnp.pi, 0.3)
    p = jnp.array([0.5, 0.0, 0.3])
    zeros = jnp.zeros(7)
    t = env.reward_terms(p, target_q, p, target_q, zeros, zeros, zeros)
    assert float(t["end_effector_pos_track"]) == pytest.approx(0.0, abs=1e-7)
    assert float(t["end_effector_pos_track_fine"]) == pytest.approx(1.0)
    assert float(t["end_effector_orientation_track"]) == pytest.approx(0.0, abs=1e-3)
    # 5 cm offset, tcp rotated 0.4 rad about its z axis (and the double cover -q).
    tilt = franka.quat_mul(target_q, jnp.array([np.cos(0.2), 0.0, 0.0, np.sin(0.2)]))
    t = env.reward_terms(p + jnp.array([0.03, 0.0, 0.04]), -tilt, p, target_q, zeros, zeros, zeros)
    assert float(t["end_effector_pos_track"]) == pytest.approx(0.05, rel=1e-5)
    assert float(t["end_effector_pos_track_fine"]) == pytest.approx(1 - np.tanh(0.5), rel=1e-5)
    assert float(t["end_effector_orientation_track"]) == pytest.approx(0.4, abs=1e-4)
    assert float(t["end_effector_orientation_track_fine"]) == pytest.approx(1 - np.tanh(4.0), rel=1e-3)
    # the fine terms' widths, as options and bound as a grid point's traced values
    wide = envs.make("franka_reach", fine_width=0.2, orientation_fine_width=0.4)
    bound = env.bind({**env.task_params(), "fine_width": np.float32(0.2), "orientation_fine_width": np.float32(0.4)})
    for e in (wide, bound):
        t2 = e.reward_terms(p + jnp.array([0.03, 0.0, 0.04]), -tilt, p, target_q, zeros, zeros, zeros)
        assert float(t2["end_effector_pos_track_fine"]) == pytest.approx(1 - np.tanh(0.25), rel=1e-5)
        assert float(t2["end_effector_orientation_track_fine"]) == pytest.approx(1 - np.tanh(1.0), rel=1e-3)
    assert wide.is_traced("fine_width") and wide.is_traced("orientation_fine_width")
    flip = franka.quat_mul(target_q, jnp.array([0.0, 1.0, 0.0, 0.0]))  # 180 deg about x
    assert float(
        env.reward_terms(p, flip, p, target_q, zeros, zeros, zeros)["end_effector_orientation_track"]
    ) == pytest.approx(np.pi, abs=1e-3)
    a, a_prev, qd = jnp.arange(7.0) / 10, jnp.full(7, 0.1), jnp.array([1.0, -2, 0, 0, 0, 0, 0.5])
    t = env.reward_terms(p, target_q, p, target_q, a, a_prev, qd)
    assert float(t["action_rate"]) == pytest.approx(float(np.sum((np.arange(7) / 10 - 0.1) ** 2)), rel=1e-5)
    assert float(t["joint_vel"]) == pytest.approx(5.25)
    w = env.reward_weights
    assert float(env.reward(t, scale=env.dt)) == pytest.approx(
        env.dt * sum(w[k] * float(v) for k, v in t.items()), rel=1e-5
    )
    assert w["end_effector_orientation_track_fine"] == 0.0  # not Isaac Lab's: off unless weighted
    fine = envs.make("franka_reach", reward_weights={"end_effector_orientation_track_fine": 0.1})
    assert float(fine.reward(t, scale=1.0) - env.reward(t, scale=1.0)) == pytest.approx(0.1, rel=1e-5)  # angle 0


def test_lift_reward_terms():
    env = envs.make("franka_lift")
    zeros8, zeros9 = jnp.zeros(8), jnp.zeros(9)
    cube = jnp.array([0.5, 0.0, 0.025])
    target = jnp.array([0.5, 0.0, 0.3])
    t = env.reward_terms(cube, cube, target, zeros8, zeros8, zeros9)
    assert float(t["reaching_object"]) == pytest.approx(1.0)
    assert float(t["lifting_object"]) == 0.0 and float(t["obj_goal_track"]) == 0.0
    t = env.reward_terms(cube + jnp.array([0.0, 0.0, 0.05]), cube, target, zeros8, zeros8, zeros9)
    assert float(t["reaching_object"]) == pytest.approx(1 - np.tanh(0.5), rel=1e-5)
    below = cube.at[2].set(0.025 + 0.039)
    above = cube.at[2].set(0.025 + 0.041)
    assert float(env.reward_terms(below, below, target, zeros8, zeros8, zeros9)["lifting_object"]) == 0.0
    t = env.reward_terms(above, above, target, zeros8, zeros8, zeros9)
    assert float(t["lifting_object"]) == 1.0
    assert float(t["obj_goal_track"]) == pytest.approx(1 - np.tanh((0.3 - 0.066) / 0.3), rel=1e-5)
    near = target - jnp.array([0.0, 0.0, 0.03])
    t = env.reward_terms(near, near, target, zeros8, zeros8, zeros9)
    assert float(t["obj_goal_track"]) == pytest.approx(1 - np.tanh(0.1), rel=1e-5)
    assert float(t["obj_goal_track_fine"]) == pytest.approx(1 - np.tanh(0.6), rel=1e-5)
    at_goal = env.reward_terms(target, target, target, jnp.ones(8), zeros8, jnp.ones(9))
    assert float(at_goal["obj_goal_track"]) == pytest.approx(1.0) and float(
        at_goal["obj_goal_track_fine"]
    ) == pytest.approx(1.0)
    assert float(at_goal["action_rate"]) == pytest.approx(8.0) and float(at_goal["joint_vel"]) == pytest.approx(9.0)


def test_isaac_lab_actuators_let_the_arm_sag_under_gravity():
    """actuators="isaac_lab": Isaac Lab's stiffness 80 / damping 4 and no gravity compensation.
    Under zero actions (targets = the default pose) our servos hold the TCP where the default
    pose puts it, while Isaac Lab's let it sag more than 12 cm lower within 2 s; with gravity
    off, Isaac Lab's servos reach the same pose, so the sag is gravity's (reach; stepped in C
    MuJoCo, as test_reach_servos_track_ik_pose already checks that MJX holds our servos' poses)."""
    with pytest.raises(
        ValueError, match=r"env option 'actuators' = 'isaac' is invalid; allowed: \['isaac_lab', 'panda'\]"
    ):
        envs.make("franka_lift", actuators="isaac")
    lift = envs.make("franka_lift", actuators="isaac_lab")
    ours = envs.make("franka_lift").mj_model
    for m in (lift.mj_model, envs.make("franka_lift", **lift.options()).mj_model):  # options rebuild it
        np.testing.assert_array_equal(m.actuator_gainprm[:7, 0], 80.0)
        np.testing.assert_array_equal(m.actuator_biasprm[:7, 1:3], [[-80.0, -4.0]] * 7)
        np.testing.assert_array_equal(m.actuator_gainprm[7], ours.actuator_gainprm[7])  # the gripper is ours
    assert float(np.max(np.asarray(lift.mjx_model.body_gravcomp))) == 0.0 < float(ours.body_gravcomp.max())

    def settle(env, gravity=True):  # TCP position [3] after 2 s at the default pose's targets (zero actions)
        m = copy.deepcopy(env.mj_model)  # C MuJoCo, the same model MJX steps: milliseconds, not a compile
        if not gravity:
            m.opt.gravity[:] = 0.0
        d = mujoco.MjData(m)
        d.qpos[:] = np.asarray(env._qpos0)
        d.ctrl[:] = np.append(np.asarray(env.arm_targets(jnp.zeros(env.action_size))), franka.FINGER_OPEN)
        mujoco.mj_step(m, d, nstep=int(round(2.0 / m.opt.timestep)))
        return d.site_xpos[env._tcp].copy()

    held = dh_chain(np.asarray(ours.key("home").qpos[:7]))[1][:3, 3]
    isaac_lab = envs.make("franka_reach", actuators="isaac_lab")
    panda, isaac = settle(envs.make("franka_reach")), settle(isaac_lab)
    assert np.abs(panda - held).max() < 0.01, panda
    assert np.isfinite(isaac).all() and isaac[2] < held[2] - 0.12, isaac
    assert np.abs(settle(isaac_lab, gravity=False) - held).max() < 0.03  # still swinging a little: damping 4


def test_target_quat_flip_yaw_moves_the_one_jump_of_the_observed_quaternion():
    """target_quat_flip_yaw: the same targets, the quaternion negated from the flip yaw on, so
    over the yaw circle it jumps there only; the default pi is Isaac Lab's sign (jump at +-pi).
    A flip at +0.85 rad lets the default pose's IK branch reach every target at (0.5, 0, 0.3),
    its upward end below the flip and its downward end above; a flip at -0.3 does not."""
    from experiments.reach_feasibility import FLIP_SCAN_YAWS, branch_reach, flip_coverage, target_yaw

    with pytest.raises(ValueError, match=r"'target_quat_flip_yaw' = 4.0 is invalid; allowed: a yaw in \[-pi, pi\] rad"):
        envs.make("franka_reach", target_quat_flip_yaw=4.0)
    isaac, flipped = envs.make("franka_reach"), envs.make("franka_reach", target_quat_flip_yaw=0.85)
    assert envs.make("franka_reach", **flipped.options()).target_quat_flip_yaw == 0.85
    keys = jax.random.split(jax.random.key(0), 256)
    (pos_i, quat_i), (pos_f, quat_f) = (jax.vmap(e.sample_target)(keys) for e in (isaac, flipped))
    np.testing.assert_array_equal(pos_i, pos_f)
    dots = np.sum(np.asarray(quat_i) * np.asarray(quat_f), axis=1)
    yaw = target_yaw(quat_i)
    np.testing.assert_allclose(dots, np.where(yaw >= 0.85, -1.0, 1.0), atol=1e-6)
    np.testing.assert_allclose(quat_i, jax.vmap(lambda y: franka.quat_from_euler_xyz(0.0, np.pi, y))(yaw), atol=1e-6)

    yaws = np.linspace(-np.pi, np.pi, 24, endpoint=False)

    def jumps(env):  # indices i where the observed quaternion jumps from yaws[i] to yaws[i + 1] (cyclic)
        q = np.asarray(jax.vmap(env.target_quat)(yaws))
        return list(np.flatnonzero(np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1) > 0.5))

    assert jumps(isaac) == [23] and jumps(flipped) == [int(np.searchsorted(yaws, 0.85)) - 1]

    reached = branch_reach(isaac.mj_model, np.array([0.5, 0.0, 0.3]), FLIP_SCAN_YAWS)
    assert flip_coverage(reached, FLIP_SCAN_YAWS, 0.85) == 1.0 > flip_coverage(reached, FLIP_SCAN_YAWS, -0.3)


def test_lift_height_option_moves_the_lifted_threshold():
    isaac = envs.make("franka_lift", lift_height=0.015)  # Isaac Lab's: cube centre above z = 0.04
    zeros8, zeros9 = jnp.zeros(8), jnp.zeros(9)
    target = jnp.array([0.5, 0.0, 0.3])
    for z, lifted in ((0.039, 0.0), (0.041, 1.0)):
        cube = jnp.array([0.5, 0.0, z])
        assert float(isaac.reward_terms(cube, cube, target, zeros8, zeros8, zeros9)["lifting_object"]) == lifted
    assert envs.make("franka_lift", **isaac.options()).lift_height == 0.015  # rebuilt from a run's config
    with pytest.raises(ValueError, match=r"'lift_height' = 0.23 is invalid; allowed: \(0, 0.225\) m"):
        envs.make("franka_lift", lift_height=0.23)  # rest 0.025 + 0.23 is above the lowest target, 0.25


def test_grasp_gate_pays_the_lift_only_once_the_tcp_reached_the_cube():
    gated = envs.make("franka_lift", grasp_gate=0.012)  # MuJoCo Playground's reached_box latch
    zeros8, zeros9 = jnp.zeros(8), jnp.zeros(9)
    cube, target = jnp.array([0.5, 0.0, 0.1]), jnp.array([0.5, 0.0, 0.3])  # raised 7.5 cm
    batted = gated.reward_terms(cube + jnp.array([0.0, 0.1, 0.0]), cube, target, zeros8, zeros8, zeros9, 0.0)
    assert float(batted["lifting_object"]) == 0.0 and float(batted["obj_goal_track"]) == 0.0
    held = gated.reward_terms(cube, cube, target, zeros8, zeros8, zeros9, 1.0)
    assert float(held["lifting_object"]) == 1.0
    assert float(held["obj_goal_track"]) == pytest.approx(1 - np.tanh(0.2 / 0.3), rel=1e-5)
    # the latch: set within 1.2 cm of the cube centre, and kept once set
    assert float(gated.reach_latch(0.0, cube + jnp.array([0.0, 0.0, 0.011]), cube)) == 1.0
    assert float(gated.reach_latch(0.0, cube + jnp.array([0.0, 0.0, 0.013]), cube)) == 0.0
    assert float(gated.reach_latch(1.0, cube + jnp.array([0.0, 0.5, 0.0]), cube)) == 1.0
    ungated = envs.make("franka_lift")  # grasp_gate 0: off, the latch is ignored
    assert float(ungated.reward_terms(cube, cube, target, zeros8, zeros8, zeros9, 0.0)["lifting_object"]) == 1.0
    state = jax.jit(gated.reset)(jax.random.key(0))
    assert float(state.info["reached"]) == 0.0  # a new episode starts unlatched


def _lift_qpos_qvel(arm, fingers: float, cube, cube_vel=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """qpos [16], qvel [15] of a crafted lift state: arm joints [7], both fingers at `fingers` (m),
    the cube upright at `cube` [3] moving at `cube_vel` [3] (m/s), the robot at rest."""
    return np.r_[arm, fingers, fingers, cube, 1.0, 0.0, 0.0, 0.0], np.r_[np.zeros(9), cube_vel, np.zeros(3)]


def test_is_held_when_both_pads_touch_the_cube_or_it_lies_between_them():
    """is_held by hand on pads 6 cm apart along y; then on crafted MJX states (mjx.forward's contacts
    and kinematics), the hand down at the pre-grasp pose of a cube at (0.5, 0) (a node of
    pregrasp_table, so exact): the fingers closed 1 mm into the 5 cm cube (both pads touch), the
    fingers wide open around it (no contact, and the pads too far apart to hold it), and the
    fingers closed with the cube resting 20 cm away (neither)."""
    left, right = jnp.array([0.0, -0.03, 0.0]), jnp.array([0.0, 0.03, 0.0])
    apart, touching, one_pad = jnp.ones(2), jnp.full(2, -1e-3), jnp.array([-1e-3, 1.0])

    def held(dist, cube, width=0.01, max_gap=0.07):
        return float(franka.is_held(dist, left, right, jnp.asarray(cube), width, max_gap))

    assert held(apart, [0.0, 0.0, 0.0]) == 1.0 and held(apart, [0.009, 0.029, 0.0]) == 1.0
    assert held(apart, [0.0, 0.031, 0.0]) == 0.0  # beyond the right pad along the axis
    assert held(apart, [0.0, 0.0, 0.011]) == 0.0 and held(apart, [0.0, 0.0, 0.011], width=0.02) == 1.0
    assert held(touching, [1.0, 0.0, 0.0]) == 1.0 and held(one_pad, [1.0, 0.0, 0.0]) == 0.0
    assert held(apart, [0.0, 0.0, 0.0], max_gap=0.059) == 0.0  # pads 6 cm apart: too open to hold
    assert envs.make("franka_lift")._closed_gap == pytest.approx(0.06)  # the 5 cm cube plus one 1 cm pad

    env = envs.make("franka_lift")
    cube = np.array([0.5, 0.0, env.cube_rest_z])
    arm = np.asarray(env.pregrasp_arm(jnp.asarray(cube[:2])))
    crafted = [
        _lift_qpos_qvel(arm, 0.024, cube),
        _lift_qpos_qvel(arm, franka.FINGER_OPEN, cube),
        _lift_qpos_qvel(arm, 0.024, cube + [0.0, 0.2, 0.0]),
    ]
    qpos, qvel = (jnp.asarray(np.stack(x), jnp.float32) for x in zip(*crafted))

    @jax.jit
    @jax.vmap
    def probe(qpos, qvel):
        data = mjx.forward(env.mjx_model, mjx.make_data(env.mjx_model).replace(qpos=qpos, qvel=qvel))
        return env.pad_cube_dist(data), env.held(data)

    dist, is_held = jax.device_get(probe(qpos, qvel))
    np.testing.assert_allclose(dist[0], -1e-3, atol=2e-4)  # each pad 1 mm into the cube
    assert (dist[1:] > 0).all()
    np.testing.assert_array_equal(is_held, [1.0, 0.0, 0.0])  # an open hand around the cube holds nothing


def test_held_gate_pays_the_lift_only_while_held_and_cube_speed_unheld_is_the_loose_cube_speed():
    """The terms by hand on a cube raised 7.5 cm, 20 cm below its goal, moving at 3 m/s: held_gate
    zeroes lifting_object and both goal terms where the cube is not held, and multiplies with
    grasp_gate's latch; cube_speed_unheld is the speed where it is not held, 0 where it is, and
    off (weight 0) by default."""
    plain, gated = envs.make("franka_lift"), envs.make("franka_lift", held_gate=True)
    both = envs.make("franka_lift", held_gate=True, grasp_gate=0.012)
    assert envs.make("franka_lift", **both.options()).held_gate and plain.reward_weights["cube_speed_unheld"] == 0.0
    zeros8, zeros9 = jnp.zeros(8), jnp.zeros(9)
    cube, target, velocity = jnp.array([0.5, 0.0, 0.1]), jnp.array([0.5, 0.0, 0.3]), jnp.array([1.0, -2.0, 2.0])
    for env, reached, held, lifted in [
        (plain, 0.0, 0.0, 1.0),
        (gated, 0.0, 0.0, 0.0),
        (gated, 0.0, 1.0, 1.0),
        (both, 1.0, 0.0, 0.0),
        (both, 0.0, 1.0, 0.0),
        (both, 1.0, 1.0, 1.0),
    ]:
        t = env.reward_terms(cube, cube, target, zeros8, zeros8, zeros9, reached, held, velocity)
        assert float(t["lifting_object"]) == lifted
        assert float(t["obj_goal_track"]) == pytest.approx(lifted * (1 - np.tanh(0.2 / 0.3)), rel=1e-5)
        assert float(t["obj_goal_track_fine"]) == pytest.approx(
            lifted * (1 - np.tanh(0.2 / 0.05)), rel=1e-4
        )  # float32: 1 - tanh(4)
        assert float(t["cube_speed_unheld"]) == pytest.approx(3.0 * (1.0 - held), rel=1e-6)
    penalised = envs.make("franka_lift", reward_weights={"cube_speed_unheld": -0.5})
    loose = plain.reward_terms(cube, cube, target, zeros8, zeros8, zeros9, 1.0, 0.0, velocity)
    assert float(penalised.reward(loose) - plain.reward(loose)) == pytest.approx(-1.5, rel=1e-5)


def test_held_gate_grid_cube_speed_and_drop_termination_on_crafted_steps():
    """One program steps crafted MJX states for both points of a grid over held_gate (their
    task params vmapped), the hand down 10 cm above the table holding its pose, fingers
    closing: (0) a cube between the fingers closed 1 mm into it, at rest (held, lifted);
    (1) a cube flung 20 cm above the hand at v0 = (1, -2, 2) m/s (not held, lifted); (2) a cube
    below the table (z -0.1 < FALL_Z); (3) one resting on the table beyond the workspace
    (x 0.95); (4) one at rest above it (z 0.85, lifted). By hand: with every new option off, the reward
    is a fresh default env's, bitwise, and the weighted sum of Isaac Lab's six terms of the
    stepped state; held_gate takes the lift and goal terms off the loose lifted cubes only;
    cube_speed_unheld is |v0 + 2 dt g| after the two free-flight substeps for the flung cube
    and 0 for the held one; FALL_Z ends (2) always, drop_termination (3) and (4) too."""
    grid = {"held_gate": [False, True]}
    point_envs = runner.Experiment(env="franka_lift", configs=[TINY] * 2, seeds=[0], grid=grid).make_envs()
    env = point_envs[0]
    tasks = runner.stack_trees([e.task_params() for e in point_envs])
    m = env.mj_model
    q0 = np.asarray(m.key("home").qpos)
    pre = np.asarray(env.pregrasp_arm(jnp.array([0.5, 0.0])))
    arm = ik(m, np.r_[pre, q0[7:]], np.array([0.5, 0.0, 0.1]), _hand_quat(m, pre))  # the TCP 10 cm up
    v0 = np.array([1.0, -2.0, 2.0])
    crafted = [
        _lift_qpos_qvel(arm, 0.024, [0.5, 0.0, 0.1]),
        _lift_qpos_qvel(arm, 0.024, [0.5, 0.0, 0.3], v0),
        _lift_qpos_qvel(arm, 0.024, [0.5, 0.0, -0.1]),
        _lift_qpos_qvel(arm, 0.024, [0.95, 0.0, env.cube_rest_z]),
        _lift_qpos_qvel(arm, 0.024, [0.5, 0.0, 0.85]),
    ]
    qpos, qvel = (jnp.asarray(np.stack(x), jnp.float32) for x in zip(*crafted))
    action = jnp.asarray(np.r_[(arm - q0[:7]) / franka.ACTION_SCALE, -1.0], jnp.float32)
    target = jnp.array([0.55, 0.05, 0.35])

    @jax.jit
    def step(tasks, qpos, qvel):  # [P] task params x [S] states -> stepped states [P, S]
        def one(task, qpos, qvel):
            bound = env.bind(task)
            state = bound.reset(jax.random.key(0))
            state = state.replace(
                pipeline_state=state.pipeline_state.replace(qpos=qpos, qvel=qvel),
                info={**state.info, "target_pos": target},
            )
            return bound.step(state, action)

        return jax.vmap(lambda task: jax.vmap(lambda q, v: one(task, q, v))(qpos, qvel))(tasks)

    out = jax.device_get(step(tasks, qpos, qvel))
    reward, metrics, data = out.reward, out.metrics, out.pipeline_state
    np.testing.assert_array_equal(metrics["held"], [[1, 0, 0, 0, 0]] * 2)
    np.testing.assert_array_equal(metrics["lifted"], [[1, 1, 0, 0, 1]] * 2)
    np.testing.assert_array_equal(out.done, [[0, 0, 1, 0, 0]] * 2)  # drop_termination off: FALL_Z only
    fresh = envs.make("franka_lift").task_params()
    np.testing.assert_array_equal(
        jax.device_get(step(runner.stack_trees([fresh, fresh]), qpos, qvel)).reward[0], reward[0]
    )
    for s in range(5):  # Isaac Lab's six terms of the stepped state (stale kinematics), weighted by hand
        terms = env.reward_terms(
            data.site_xpos[0, s, env._tcp],
            data.xpos[0, s, env._cube],
            target,
            action,
            jnp.zeros(8),
            data.qvel[0, s, :9],
        )
        expected = env.dt * sum(w * float(terms[k]) for k, w in franka.FrankaLift.REWARD_WEIGHTS.items() if w != 0)
        assert float(reward[0, s]) == pytest.approx(expected, rel=1e-6), s
    assert reward[1, [0, 2, 3]].tolist() == reward[0, [0, 2, 3]].tolist()  # held, or not lifted
    for s in (1, 4):  # lifted, not held: held_gate takes the lift's pay off
        d = metrics["cube_target_dist"][1, s]
        lift_pay = env.dt * (15.0 + 16.0 * (1 - np.tanh(d / 0.3)) + 5.0 * (1 - np.tanh(d / 0.05)))
        assert float(reward[0, s] - reward[1, s]) == pytest.approx(lift_pay, rel=1e-5), s

    only_speed = {k: np.float32(k == "cube_speed_unheld") for k in env.reward_weights}
    speed = jax.device_get(
        step({**tasks, "reward_weights": {k: np.full(2, w) for k, w in only_speed.items()}}, qpos, qvel)
    ).reward
    v1 = v0 + 2 * m.opt.timestep * m.opt.gravity  # two substeps of free flight
    np.testing.assert_allclose(speed[:, 1], env.dt * np.linalg.norm(v1), rtol=1e-5)
    np.testing.assert_array_equal(speed[:, 0], 0.0)
    drop = runner.stack_trees([fresh, {**fresh, "drop_termination": np.asarray(True)}])
    np.testing.assert_array_equal(jax.device_get(step(drop, qpos, qvel)).done, [[0, 0, 1, 0, 0], [0, 0, 1, 1, 1]])
    for z, ends in ((franka.FrankaLift.FALL_Z - 1e-3, 1.0), (franka.FrankaLift.FALL_Z + 1e-3, 0.0)):
        for on in (False, True):
            assert float(envs.make("franka_lift", drop_termination=on).terminated(jnp.array([0.5, 0.0, z]))) == ends
    on = envs.make("franka_lift", drop_termination=True)
    (x_low, y_low, _), (x_high, y_high, z_high) = on.WORKSPACE_LOW, on.WORKSPACE_HIGH
    for pos, ends in (
        ([x_high - 1e-3, y_low + 1e-3, z_high - 1e-3], 0.0),
        ([x_high + 1e-3, 0.0, 0.1], 1.0),
        ([x_low - 1e-3, 0.0, 0.1], 1.0),
        ([0.5, y_low - 1e-3, 0.1], 1.0),
        ([0.5, y_high + 1e-3, 0.1], 1.0),
        ([0.5, 0.0, z_high + 1e-3], 1.0),
    ):
        assert float(on.terminated(jnp.array(pos))) == ends, pos


def test_held_and_drop_options_are_traced_and_invalid_values_are_refused_before_compiling(monkeypatch):
    rows = {name: (kind, default) for name, kind, default in envs.describe_options("franka_lift")}
    assert rows["held_gate"] == ("traced", False) and rows["drop_termination"] == ("traced", False)
    assert rows["held_width"] == ("traced", 0.01) and rows["reward_weights.cube_speed_unheld"] == ("traced", 0.0)
    assert {"held_gate", "held_width", "drop_termination"} <= set(envs.make("franka_lift").task_params())
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))
    for option, value, allowed in (
        ("held_gate", 2, "true or false"),
        ("held_width", -1, "metres > 0"),
        ("drop_termination", "maybe", "true or false"),
    ):
        with pytest.raises(ValueError, match=rf"env option '{option}' = {value!r} is invalid; allowed: {allowed}"):
            envs.make("franka_lift", **{option: value})
    bad = runner.Experiment(env="franka_lift", configs=[TINY] * 2, grid={"held_gate": [False, 2]})
    with pytest.raises(ValueError, match=r"env option 'held_gate' = 2 is invalid"):
        runner.run(bad, progress=False)


def test_grasp_solref_sets_the_contact_time_constant_of_the_cube_and_pads_only():
    """grasp_solref: solref[0] of the cube and both finger pads in the MuJoCo and the MJX model,
    every other geom's solref as in the MJCF; static (it builds the model), and refused <= 0."""
    plain, stiff = envs.make("franka_lift"), envs.make("franka_lift", grasp_solref=0.01, timestep=0.005)
    ids = [plain.mj_model.geom(n).id for n in ("cube", "left_pad", "right_pad")]
    others = np.setdiff1d(np.arange(plain.mj_model.ngeom), ids)
    for model in (stiff.mj_model.geom_solref, np.asarray(stiff.mjx_model.geom_solref)):
        np.testing.assert_allclose(model[ids, 0], 0.01)
        np.testing.assert_allclose(model[ids, 1], plain.mj_model.geom_solref[ids, 1])
        np.testing.assert_allclose(model[others], plain.mj_model.geom_solref[others])
    assert envs.make("franka_lift", **stiff.options()).grasp_solref == 0.01 and not stiff.is_traced("grasp_solref")
    with pytest.raises(ValueError, match="grasp_solref"):
        envs.make("franka_lift", grasp_solref=0.0)


def test_pregrasp_start_puts_the_open_fingers_around_the_cube(lift):
    """pregrasp_fraction: that share of episodes starts with the TCP at the cube centre (MuJoCo C
    kinematics), the hand pointing down; closing the fingers there and raising the hand lifts
    the cube in MJX, so the start is a grasp a policy can learn to finish."""
    env, _, reset, rollout = lift
    m = env.mj_model
    d = mujoco.MjData(m)
    pre = envs.make("franka_lift", pregrasp_fraction=1.0)
    states = jax.jit(jax.vmap(pre.reset))(jax.random.split(jax.random.key(3), 64))
    for qpos in np.asarray(states.pipeline_state.qpos):
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        assert np.linalg.norm(d.site("tcp").xpos - d.body("cube").xpos) < 2e-3
        np.testing.assert_allclose(d.body("hand").xmat.reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-3)
        np.testing.assert_allclose(qpos[7:9], franka.FINGER_OPEN)
    half = envs.make("franka_lift", pregrasp_fraction=0.5)
    arms = np.asarray(
        jax.jit(jax.vmap(half.reset))(jax.random.split(jax.random.key(4), 400)).pipeline_state.qpos[:, :7]
    )
    at_default = np.all(arms == np.asarray(m.key("home").qpos[:7], np.float32), axis=1)
    assert 160 <= (~at_default).sum() <= 240  # 200 +- 4 binomial std
    # Close on the cube from the pre-grasp pose, then raise the TCP 10 cm (MJX, the batched wrapper).
    state = reset(jax.random.key(5))
    cubes = np.asarray(state.pipeline_state.qpos[:, 9:12])
    q_pre = np.asarray(jax.vmap(env.pregrasp_arm)(jnp.asarray(cubes[:, :2])))
    state = state.replace(
        pipeline_state=state.pipeline_state.replace(qpos=state.pipeline_state.qpos.at[:, :7].set(q_pre))
    )
    q0 = np.asarray(m.key("home").qpos)
    q_up = np.stack([ik(m, np.r_[q, q0[7:]], c + [0, 0, 0.1], _hand_quat(m, q)) for q, c in zip(q_pre, cubes)])
    close, rise = 15, 40
    arm = np.concatenate(
        [np.repeat(q_pre[None], close, 0), q_pre + np.linspace(0, 1, rise)[:, None, None] * (q_up - q_pre)]
    )
    actions = np.concatenate([(arm - q0[:7]) / franka.ACTION_SCALE, -np.ones(arm.shape[:2] + (1,))], -1)
    _, out = rollout(state, jnp.asarray(actions, jnp.float32))
    cube_z = np.asarray(out["qpos"])[-1, :, 11]
    assert (cube_z > 0.025 + 0.08).all(), cube_z


def _hand_quat(m: mujoco.MjModel, q_arm: np.ndarray) -> np.ndarray:
    """The hand's orientation (wxyz) at arm joints `q_arm` (MuJoCo C kinematics)."""
    d = mujoco.MjData(m)
    d.qpos[:7] = q_arm
    mujoco.mj_kinematics(m, d)
    return d.body("hand").xquat.copy()


def test_curriculum_scales_penalties():
    terms = {"action_rate": jnp.array(2.0), "joint_vel": jnp.array(3.0), "reaching_object": jnp.array(1.0)}
    lift = envs.make("franka_lift", curriculum=True)
    early = lift.curriculum_terms(terms, {"total_steps": jnp.array(9_999.0)})
    late = lift.curriculum_terms(terms, {"total_steps": jnp.array(10_000.0)})
    assert float(early["action_rate"]) == 2.0 and float(late["action_rate"]) == 2000.0
    assert float(late["joint_vel"]) * lift.reward_weights["joint_vel"] == pytest.approx(3.0 * -0.1)
    assert float(late["reaching_object"]) == 1.0
    reach = envs.make("franka_reach", curriculum=True)
    late = reach.curriculum_terms(terms, {"total_steps": jnp.array(4_500.0)})
    assert float(late["action_rate"]) * reach.reward_weights["action_rate"] == pytest.approx(2.0 * -0.005)
    assert float(late["joint_vel"]) * reach.reward_weights["joint_vel"] == pytest.approx(3.0 * -0.001)
    assert float(reach.curriculum_terms(terms, {})["action_rate"]) == 2.0  # no total_steps: off
    assert float(envs.make("franka_reach").curriculum_terms(terms, {"total_steps": 1e6})["action_rate"]) == 2.0


# --------------------------------------------------------------- physics
def test_scripted_grasp_holds_cube(lift):
    """IK waypoints (CPU) -> joint targets; MJX runs the grasp through the batched wrapper."""
    env, _, reset, rollout = lift
    m = env.mj_model
    state = reset(jax.random.key(0))
    q0 = np.asarray(m.key("home").qpos)
    dt = env.dt

    limits = np.asarray(franka.JOINT_SPEED_LIMITS)

    ramp = 0.2  # trapezoidal speed profile: accelerate for 20% of the time, cruise, decelerate

    def smooth(qa, qb, n):
        t = np.linspace(0.0, 1.0, n)[:, None]
        peak = 1.0 / (1.0 - ramp)  # cruise speed, in units of the mean speed
        s = np.where(
            t < ramp,
            0.5 * peak * t**2 / ramp,
            np.where(t < 1 - ramp, peak * (t - 0.5 * ramp), 1.0 - 0.5 * peak * (1 - t) ** 2 / ramp),
        )
        return qa + s * (qb - qa)

    waypoints = []  # per env: default, above, grasp, grasp (closing), up
    for cube in np.asarray(state.pipeline_state.qpos[:, 9:12]):
        q_above = ik(m, q0, cube + [0, 0, 0.12], DOWN)
        q_grasp = ik(m, np.r_[q_above, q0[7:]], cube, DOWN)
        q_up = ik(m, np.r_[q_grasp, q0[7:]], cube + [0, 0, 0.10], DOWN)
        waypoints.append([q0[:7], q_above, q_grasp, q_grasp, q_up])
    waypoints = np.asarray(waypoints)  # [N, 5, 7]
    # Segment durations (shared by all envs): as given, or longer where the joint speed
    # limits need it (the profile's cruise speed at the limit, plus 10% margin).
    gripper = [1.0, 1.0, -1.0, -1.0]
    steps_of = []
    for k, seconds in enumerate([0.8, 0.5, 0.3, 0.5]):
        need = 1.1 / (1.0 - ramp) * (np.abs(waypoints[:, k + 1] - waypoints[:, k]) / limits).max()
        steps_of.append(int(round(max(seconds, need) / dt)))
    lifted_at = sum(steps_of)
    hold = slice(lifted_at + 5, lifted_at + 5 + int(2.0 / dt))  # 2 s after the lift
    assert hold.stop <= env.episode_length, steps_of
    plans = []
    for wp in waypoints:
        q = np.concatenate(
            [smooth(wp[k], wp[k + 1], n) for k, n in enumerate(steps_of)] + [np.repeat(wp[-1:], N_STEPS - lifted_at, 0)]
        )
        g = np.concatenate(
            [np.full(n, gripper[k]) for k, n in enumerate(steps_of)] + [np.full(N_STEPS - lifted_at, -1.0)]
        )
        plans.append(np.c_[(q - q0[:7]) / franka.ACTION_SCALE, g])
    actions = jnp.asarray(np.stack(plans, axis=1), dtype=jnp.float32)
    assert actions.shape == (N_STEPS, N_ENVS, 8)
    _, out = rollout(state, actions)
    steps = np.asarray(out["steps"])
    assert (steps[hold.stop - 1] == hold.stop).all(), "no reset may interrupt the grasp"
    cube_z = np.asarray(out["qpos"])[hold, :, 11]
    assert (cube_z > 0.025 + 0.09).all(), cube_z.min(axis=0)
    assert (cube_z[0] - cube_z[-1] < 0.01).all(), "cube slipped"
    fingers = np.asarray(out["qpos"])[hold, :, 7:9]
    assert (np.abs(fingers - 0.025) < 0.003).all(), "fingers not closed on the 5 cm cube"
    lifted_reward = np.asarray(out["reward"])[hold]
    assert (lifted_reward > 15 * env.dt).all()  # lifting_object is paid during the hold


def test_palm_pressed_on_the_table_does_not_launch_the_cube(lift):
    """A state from a lift policy that farmed `lifting_object` by launching the cube: the palm
    presses 1 cm into the table beside the cube, which rests on the table. With 4 Newton
    iterations, one MJX step sent the cube up at 10 m/s; MuJoCo C (float64, 100 iterations)
    gives < 0.1 m/s. The MJX step must agree with MuJoCo C."""
    env = lift[0]
    qpos = [
        -1.53129,
        1.63918,
        0.74789,
        -1.91114,
        -1.54278,
        3.77342,
        0.53252,
        0.0101,
        0.01002,
        0.61299,
        -0.18453,
        0.02496,
        0.96215,
        0.02565,
        -0.02376,
        0.27027,
    ]
    qvel = [
        2.0023,
        -0.727,
        -1.8707,
        0.6974,
        0.7936,
        2.4402,
        -2.4559,
        -0.7587,
        -0.7883,
        -0.1227,
        -0.2016,
        -0.1283,
        -0.4617,
        -7.1167,
        2.0636,
    ]
    ctrl = [-1.1546, 2.8738, 1.4003, -1.3053, 1.8524, 4.8747, 0.795, 0.04]
    m = copy.deepcopy(env.mj_model)
    m.opt.iterations, m.opt.ls_iterations = 100, 50
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
    mujoco.mj_step(m, d)
    reference = d.qvel[9:12]  # the cube's linear velocity
    assert np.linalg.norm(reference) < 0.1
    data = mjx.make_data(env.mjx_model).replace(qpos=jnp.array(qpos), qvel=jnp.array(qvel), ctrl=jnp.array(ctrl))
    cube_vel = np.asarray(jax.jit(mjx.step)(env.mjx_model, data).qvel[9:12])
    np.testing.assert_allclose(cube_vel, reference, atol=0.05)


def test_reach_servos_track_ik_pose(reach):
    """Holding the IK solution of each env's first target as the action reaches it (success)."""
    env, _, reset, rollout = reach
    m = env.mj_model
    state = reset(jax.random.key(5))
    q0 = np.asarray(m.key("home").qpos)
    plans = []
    for pos, quat in zip(np.asarray(state.info["target_pos"]), np.asarray(state.info["target_quat"])):
        q = ik(m, q0, pos, quat)
        plans.append(np.tile((q - q0[:7]) / franka.ACTION_SCALE, (N_STEPS, 1)))
    _, out = rollout(state, jnp.asarray(np.stack(plans, axis=1), dtype=jnp.float32))
    first_command = slice(int(1.5 / env.dt), int(4.0 / env.dt))  # before the 4 s resample
    metrics = {k: np.asarray(v)[first_command] for k, v in out["metrics"].items()}
    assert (metrics["success"] == 1.0).all()
    assert metrics["pos_error"].max() < 0.005 and metrics["orient_error"].max() < 0.02


@pytest.mark.parametrize("task", ["reach", "lift"])
def test_random_actions_stay_finite(task, request):
    env, wrapped, reset, rollout = request.getfixturevalue(task)
    state = reset(jax.random.key(1))
    # Unclipped policies emit large actions: targets jump by up to 1.5 rad per step.
    actions = jax.random.uniform(jax.random.key(2), (N_STEPS, N_ENVS, env.action_size), minval=-3.0, maxval=3.0)
    final, out = rollout(state, actions)
    obs, reward = np.asarray(out["obs"]), np.asarray(out["reward"])
    assert obs.shape == (N_STEPS, N_ENVS, env.observation_size)
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    assert np.abs(np.asarray(out["qpos"])[..., :9]).max() < 4.0
    # The joints move no faster than the Panda's limits: measured from the positions, over
    # control steps that did not end in a reset (and the servos really push against them).
    q = np.asarray(out["qpos"])[..., : franka.ARM_DOF]
    moving = np.asarray(out["done"])[1:] == 0
    speed = (np.abs(np.diff(q, axis=0)) / env.dt)[moving].max(axis=0)
    limits = np.asarray(franka.JOINT_SPEED_LIMITS)
    assert (speed <= limits * (1 + 1e-4)).all(), speed
    assert (speed > 0.9 * limits).any()
    assert (np.abs(np.asarray(out["qvel"])[..., : franka.ARM_DOF]) <= limits + 1e-5).all()
    steps = np.asarray(out["steps"])
    if task == "reach":
        # Time limit resets at 360 steps; the target is resampled every 120 steps.
        assert (steps[wrapped.episode_length - 1] == 0).all()
        changed = np.any(np.diff(np.asarray(out["target_pos"]), axis=0) != 0, axis=-1)
        expected = steps[1:] % 120 == 0
        np.testing.assert_array_equal(changed, expected)


def test_reach_targets_are_feasible_within_the_joint_limits():
    """IK reaches the sampled targets within the success tolerance: success is not capped
    by the task (experiments.reach_feasibility; 299 of 300 with the defaults)."""
    from experiments import reach_feasibility

    fraction, misses = reach_feasibility.reachable_fraction(20, restarts=3)
    assert fraction >= 0.95, misses


def test_process_flags_come_from_the_entry_point_not_from_importing_the_library():
    """In a fresh process, importing the library (envs, every task, the learner) leaves
    MUJOCO_GL and XLA_FLAGS as they were; `process.configure()` then, on a CPU-only install,
    turns off XLA's fusion emitters and its concurrency-optimized scheduler (ppo_mjx/process.py
    says why) and picks a headless GL, leaving a flag the user set as set; XLA starts with them."""
    import subprocess
    import sys

    code = (
        "import os; before = (os.environ.get('MUJOCO_GL'), os.environ['XLA_FLAGS'])\n"
        "import envs, envs.franka, envs.biped, envs.pendulum, ppo_mjx.train, ppo_mjx.evaluate, ppo_mjx.runner\n"
        "assert (os.environ.get('MUJOCO_GL'), os.environ['XLA_FLAGS']) == before, 'an import set process flags'\n"
        "from ppo_mjx import process; process.configure()\n"
        "import jax; jax.numpy.ones(1).block_until_ready()\n"
        "print('MUJOCO_GL=' + os.environ['MUJOCO_GL']); print('XLA_FLAGS=' + os.environ['XLA_FLAGS'])"
    )
    for user_flags, expected in [
        ("", ["--xla_cpu_use_fusion_emitters=false", "--xla_cpu_enable_concurrency_optimized_scheduler=false"]),
        (
            "--xla_cpu_use_fusion_emitters=true",
            ["--xla_cpu_use_fusion_emitters=true", "--xla_cpu_enable_concurrency_optimized_scheduler=false"],
        ),
    ]:
        env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
        env.update(XLA_FLAGS=user_flags, JAX_PLATFORMS="cpu")
        out = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0, out.stderr[-2000:]
        lines = dict(l.split("=", 1) for l in out.stdout.splitlines() if l.startswith(("MUJOCO_GL=", "XLA_FLAGS=")))
        assert sorted(lines["XLA_FLAGS"].split()) == sorted(expected)
        assert lines["MUJOCO_GL"] in ("egl", "osmesa")


def test_fixable_in_place_tells_a_correction_from_a_turn_through_the_stop():
    """reach_feasibility.fixable_in_place: the target is the hand at the default pose with joint
    7 at -1.39 rad, 2.0 rad past its upper stop (+2.90). From -0.5 local IK gets there; from the
    stop, and from +2.0 (where the short way round is up through the stop), it cannot."""
    from experiments import reach_feasibility

    m = envs.make("franka_reach").mj_model
    home = np.asarray(m.key("home").qpos, np.float64)

    def with_joint7(q7):
        q = home.copy()
        q[franka.ARM_DOF - 1] = q7
        return q

    d = mujoco.MjData(m)
    d.qpos[:] = with_joint7(m.jnt_range[franka.ARM_DOF - 1, 1] + 2.0 - 2 * np.pi)
    mujoco.mj_kinematics(m, d)
    pos, quat = d.site_xpos[m.site("tcp").id].copy(), d.xquat[m.body("hand").id].copy()
    starts = np.stack([with_joint7(q7) for q7 in (-0.5, m.jnt_range[franka.ARM_DOF - 1, 1], 2.0)])
    fixed = reach_feasibility.fixable_in_place(m, starts, np.tile(pos, (3, 1)), np.tile(quat, (3, 1)))
    assert fixed.tolist() == [True, False, False]


def test_success_by_yaw_bins_a_policy_by_its_target_yaw():
    """reach_feasibility.success_by_yaw on a policy that holds the default pose (action 0):
    yaw is recovered from the target quaternion, every episode lands in one bin, and each
    bin's median orientation error is the angle between the default hand and its targets
    (computed here from the reset targets and CPU forward kinematics), with joint 7 back at
    its default 0.741 rad, and the misses IK fixes from there; a policy that turns joint 7 into
    its upper stop misses there."""
    from experiments import reach_feasibility
    from ppo_mjx import evaluate

    yaws = np.linspace(-3.1, 3.1, 13)
    quats = np.stack([np.asarray(franka.quat_from_euler_xyz(0.0, jnp.pi, y)) for y in yaws])
    np.testing.assert_allclose(reach_feasibility.target_yaw(quats), yaws, atol=1e-5)

    env = envs.make("franka_reach", episode_seconds=3.0)  # the first target only (resampled at 4 s)
    policy = evaluate.Policy(env, None, None, None, lambda obs: jnp.zeros(obs.shape[:-1] + (env.action_size,)), 0, "")
    n = 32
    rows = reach_feasibility.success_by_yaw(policy, num_envs=n, bins=4, seed=3, fix_misses=True)
    assert sum(r["episodes"] for r in rows) == n

    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key("home").qpos
    mujoco.mj_forward(m, d)
    hand = jnp.asarray(d.xquat[m.body("hand").id], jnp.float32)
    reset = jax.jit(envs.wrap(env, n).reset)(jax.random.PRNGKey(3)).info
    targets = np.asarray(reset["target_quat"])
    expected = np.asarray(jax.vmap(lambda q: franka.quat_angle(hand, q))(jnp.asarray(targets)))
    which = np.clip(np.digitize(reach_feasibility.target_yaw(targets), np.linspace(-np.pi, np.pi, 5)) - 1, 0, 3)
    from_home = reach_feasibility.fixable_in_place(
        m,
        np.tile(m.key("home").qpos, (n, 1)),
        np.asarray(reset["target_pos"], np.float64),
        np.asarray(targets, np.float64),
    )
    for b, row in enumerate(rows):
        assert row["episodes"] == (which == b).sum()
        assert row["orient_error_median"] == pytest.approx(np.median(expected[which == b]), abs=0.03)
        # every episode missed and stopped at the default pose, so IK from there is the reference
        assert row["misses_fixed_in_place"] == pytest.approx(from_home[which == b].mean(), abs=1.01 / row["episodes"])
        assert row["success"] == 0 and np.isnan(row["joint7_hits_median"])
        assert row["joint7_misses_median"] == pytest.approx(m.key("home").qpos[franka.ARM_DOF - 1], abs=0.02)
    assert reach_feasibility.yaw_table(rows).splitlines()[2].endswith(f"| {rows[0]['misses_fixed_in_place']:.2f} |")

    into_the_stop = jnp.zeros(env.action_size).at[franka.ARM_DOF - 1].set(10.0)  # q7* = 0.74 + 5 > 2.90
    push = lambda obs: jnp.broadcast_to(into_the_stop, obs.shape[:-1] + into_the_stop.shape)
    policy = evaluate.Policy(env, None, None, None, push, 0, "")
    rows = reach_feasibility.success_by_yaw(policy, num_envs=n, bins=4, seed=3)
    for row in rows:
        assert row["joint7_misses_median"] == pytest.approx(m.jnt_range[franka.ARM_DOF - 1, 1], abs=0.02)
    assert reach_feasibility.yaw_table(rows).splitlines()[2].endswith(f"| - / {rows[0]['joint7_misses_median']:+.2f} |")

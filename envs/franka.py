"""Franka Panda reach and cube lift, after Isaac Lab's Isaac-Reach-Franka-v0 and
Isaac-Lift-Cube-Franka-v0, on our own primitive-geom Panda (assets/franka_panda.xml).

Robot. World = robot base frame; the table top is the plane z = 0. The end effector
("TCP") is site "tcp", 0.1034 m beyond the flange along the hand z axis (the centre
of the finger pads, Isaac Lab's ee_frame offset); its orientation is the hand's.
Arm joints are position servos with gravity compensation (kp 300 / kv 30 on joints
1-4, 100 / 10 on 5-7, force-limited 87 / 12 N m, speed-limited 2.175 / 2.61 rad/s
after every substep as PhysX limits Isaac Lab's Panda); the implicitfast integrator
treats the servo damping implicitly, so these gains are stable at 1/60 s. Arm action
a [7] sets the servo targets q* = q_default + 0.5 a (clamped to the joint limits by
the actuators' ctrlrange); actions are not clipped, as in Isaac Lab.

actuators (ARM_ACTUATORS): "panda" (default) is the servo model above. "isaac_lab" is
Isaac Lab's FRANKA_PANDA_CFG as its reach and lift tasks use it: stiffness 80 / damping 4
on all seven arm joints and gravity acting on the robot (no compensation), so the arm
sags below its joint targets (the TCP settles ~17 cm lower at the default pose) and a
policy's offsets must hold it up. Same effort and speed limits.

Reward = dt * sum(weight * term). Rewards and metrics use the kinematics MJX computed
at the start of the last physics substep (one substep stale, no extra FK pass);
observations use qpos/qvel only, so reset needs no forward pass (reach's observe_pose_error
observes the same stale kinematics, and its reset runs one kinematics pass). Metrics at reset are
zeros (the wrapper reads them at an episode's final step).

curriculum=True (Isaac's modify_reward_weight): once State.info["total_steps"]
(kept by envs.wrappers.TrainingWrapper; 0 when absent) reaches CURRICULUM_STEPS, the
weights of the CURRICULUM terms are multiplied by the listed factors.

FrankaReach, 1/60 s physics x 2 substeps (30 Hz), 12 s episodes.
  Observation [28]: arm q - q_default (7), arm qdot (7), target pose in the base frame
    (pos 3, quat wxyz 4), last action (7). Fingers are held open (not actuated by a).
  Target: pos x in [0.35, 0.65], y in [-0.2, 0.2], z in [0.15, 0.5]; orientation
    roll 0, pitch pi (TCP z down), yaw in [-pi, pi]; resampled every 4 s.
    target_quat_flip_yaw (rad, default pi: Isaac Lab's sign): the observed quaternion is
    negated for yaws from it on, so its one jump can sit where the arm switches IK branches.
    observe_pose_error (default False): 6 more observations [34], the TCP's position error
    (target - TCP, 3) and orientation error (rotation vector hand -> target, 3), base frame.
    observe_branch (default False): 4 more, appended last: the target's sin yaw, cos yaw and
    joint 7's distances to its lower and upper stops (rad).
  Reset: arm q = q_default * U(0.5, 1.5) per joint, clipped to the limits; qdot = 0.
  The default pose tilts the TCP z axis 0.8 rad from vertical, so pitch-pi targets
  need joint-6 offsets of ~1 rad, i.e. |a| up to ~2.3: the policy's actions must not
  be squashed to [-1, 1].
  Terms: end_effector_pos_track -0.2 (|p - p*|), end_effector_pos_track_fine +0.1
    (1 - tanh(|p - p*| / fine_width), 0.1 m), end_effector_orientation_track -0.1 (rotation angle
    between TCP and target), end_effector_orientation_track_fine 0 (1 - tanh(angle / orientation_fine_width), 0.1 rad;
    not in Isaac Lab's table, so off unless reward_weights gives it a weight), action_rate
    -1e-4 (|a - a_prev|^2), joint_vel -1e-4 (|arm qdot|^2). Curriculum (4,500 steps):
    action_rate x50 (-> -0.005), joint_vel x10 (-> -0.001).
  Metrics: pos_error (m), orient_error (rad), success (pos < 0.02 and orient < 0.1).

FrankaLift, 0.01 s physics x 2 substeps (50 Hz), 5 s episodes.
  Observation [32]: robot q - q_default (9, incl. the two fingers), robot qdot (9),
    cube position (3), target position (3), last action (8); all in the base frame.
  Action [8]: 7 arm offsets as above + gripper (< 0 closes to 0, >= 0 opens to 0.04).
  Reset: robot at the default pose, at rest. Cube: 5 cm, 0.1 kg, spawned at (0.5 + U(-0.1, 0.1), U(-0.25, 0.25)) on the table;
    target x in [0.4, 0.6], y in [-0.25, 0.25], z in [0.25, 0.5], once per episode.
  Terms (d_o = |TCP - cube|, d_g = |cube - target|, lifted = cube z > rest + lift_height):
    reaching_object +1 (1 - tanh(d_o / 0.1)), lifting_object +15 (lifted),
    obj_goal_track +16 (lifted * (1 - tanh(d_g / 0.3))), obj_goal_track_fine +5
    (std 0.05), action_rate -1e-4, joint_vel -1e-4 (all 9 robot joints). Curriculum
    (10,000 steps): both x1000 (-> -0.1).
    cube_speed_unheld 0 (the cube's linear speed, m/s, while it is not held; off unless weighted).
  Terminates when the cube falls off the table (cube z < FALL_Z = -0.05, Isaac Lab's object_dropping).
  Metrics: lifted, cube_target_dist (m), success (cube within 5 cm of the target), held (`is_held`).
  grasp_gate (m, default 0 = off): lifting_object and the goal terms pay only once the TCP
    has been within this distance of the cube centre in the episode (Playground's 0.012 m latch).
  held_gate (default False): lifting_object and the goal terms pay only while the cube is held:
    both finger pads touch it, or the pads are closed on it (at most the cube's width plus a pad's
    thickness plus held_width apart) with its centre between them, within held_width (m, default
    0.01) of the axis joining them. Both gates multiply.
  drop_termination (default False): the episode also ends when the cube leaves the WORKSPACE box
    around the robot base (its floor is FALL_Z), e.g. when it is flung.
  pregrasp_fraction (default 0): that share of episodes starts at the pre-grasp pose (TCP at
    the cube centre, hand down, fingers open; IK table `pregrasp_table`), a CPU proxy.
  lift_height (m, default 0.04): lifted means the cube is raised more than this above its
    resting height, as the task's table defines it. Isaac Lab's object_is_lifted compares
    the cube centre's world z with minimal_height = 0.04 on a table at z = 0, i.e. its
    4.8 cm cube is raised 1.6 cm; lift_height=0.015 is that for our 5 cm cube.
"""

from __future__ import annotations

import functools
import os
from typing import Any, Mapping, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.base import ASSETS, MjxTask, bool_option, number_option

ARM_DOF = 7
ACTION_SCALE = 0.5
# The Panda's joint speed limits (rad/s; datasheet, and Isaac Lab's velocity_limit, which
# PhysX enforces on the articulation). MuJoCo has no joint speed limit, so they are
# applied after every physics substep. Without them the servos swung joints at up to
# ~12 rad/s and batted the lift cube into the air, which a lift policy learned to exploit.
JOINT_SPEED_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
FINGER_OPEN = 0.04
REACH_SUCCESS = (0.02, 0.1)  # default: reach succeeds within this position (m) and orientation (rad) error


class ArmServos(NamedTuple):
    """Position-servo gains of the seven arm joints, and whether gravity is compensated."""

    kp: float
    kv: float
    gravity_compensation: bool


# per `actuators` option; None: the MJCF's servos (armature 0.1 is kept in every model)
ARM_ACTUATORS = {"panda": None, "isaac_lab": ArmServos(kp=80.0, kv=4.0, gravity_compensation=False)}


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product of wxyz quaternions [4] x [4] -> [4]."""
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return jnp.concatenate([jnp.stack([w1 * w2 - v1 @ v2]), w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])


def target_yaw_sin_cos(quat: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(sin yaw, cos yaw) [...] of wxyz quaternions [..., 4] of the form Rz(yaw) Ry(pi), either
    sign: the x axis they rotate is (-cos yaw, -sin yaw, 0)."""
    w, x, y, z = jnp.moveaxis(jnp.asarray(quat), -1, 0)
    return -2.0 * (x * y + w * z), -(1.0 - 2.0 * (y * y + z * z))


def quat_from_euler_xyz(roll: jax.Array, pitch: jax.Array, yaw: jax.Array) -> jax.Array:
    """wxyz quaternion [4] of Rz(yaw) Ry(pitch) Rx(roll) (Isaac Lab's convention)."""
    cr, sr = jnp.cos(roll / 2), jnp.sin(roll / 2)
    cp, sp = jnp.cos(pitch / 2), jnp.sin(pitch / 2)
    cy, sy = jnp.cos(yaw / 2), jnp.sin(yaw / 2)
    return jnp.stack(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )


def _relative_quat(q1: jax.Array, q2: jax.Array) -> jax.Array:
    """q1 q2^-1 (wxyz [4]), signed to w >= 0: the short way from orientation q2 to q1."""
    err = quat_mul(q1, q2 * jnp.array([1.0, -1.0, -1.0, -1.0]))
    return jnp.where(err[0] < 0.0, -err, err)


def quat_angle(q1: jax.Array, q2: jax.Array) -> jax.Array:
    """Rotation angle in [0, pi] between orientations q1 and q2 (wxyz [4])."""
    err = _relative_quat(q1, q2)
    return 2.0 * jnp.arctan2(jnp.linalg.norm(err[1:]), err[0])


def quat_error(q1: jax.Array, q2: jax.Array) -> jax.Array:
    """Rotation vector [3] (axis * quat_angle) of the rotation q1 q2^-1, which turns
    orientation q2 into q1 (wxyz [4]; either sign of either quaternion)."""
    err = _relative_quat(q1, q2)
    sin_half = jnp.linalg.norm(err[1:])
    # angle / sin(angle / 2) -> 2 as the angle -> 0 (w -> 1)
    angle_per_sin = jnp.where(sin_half > 1e-9, 2.0 * jnp.arctan2(sin_half, err[0]) / jnp.maximum(sin_half, 1e-9), 2.0)
    return angle_per_sin * err[1:]


def solve_ik(
    m: mujoco.MjModel, qpos: np.ndarray, pos: np.ndarray, quat: np.ndarray, iterations: int = 300, tol: float = 1e-7
) -> tuple[np.ndarray, float, float]:
    """Arm joints [7] that put the TCP at `pos` [3] with hand orientation `quat` (wxyz [4]),
    by damped least squares from `qpos` [nq] within the joint limits (MuJoCo C, host side).
    Returns (q [7], position error m, orientation error rad) of the best iterate."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    tcp, hand = m.site("tcp").id, m.body("hand").id
    jacp, jacr, rot = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros(3)
    for _ in range(iterations):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mju_subQuat(rot, quat, d.xquat[hand])
        err = np.concatenate([pos - d.site_xpos[tcp], d.xmat[hand].reshape(3, 3) @ rot])
        if np.linalg.norm(err) < tol:
            break
        mujoco.mj_jacSite(m, d, jacp, jacr, tcp)
        J = np.vstack([jacp, jacr])[:, :ARM_DOF]
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
        dq *= min(1.0, 0.2 / np.abs(dq).max())
        d.qpos[:ARM_DOF] = np.clip(d.qpos[:ARM_DOF] + dq, m.jnt_range[:ARM_DOF, 0], m.jnt_range[:ARM_DOF, 1])
    mujoco.mj_kinematics(m, d)
    mujoco.mju_subQuat(rot, quat, d.xquat[hand])
    return d.qpos[:ARM_DOF].copy(), float(np.linalg.norm(pos - d.site_xpos[tcp])), float(np.linalg.norm(rot))


@functools.lru_cache(maxsize=None)
def pregrasp_table(xml: str, cells: tuple[int, int] = (9, 21)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pre-grasp arm poses over the lift cube's spawn range: (xs [X], ys [Y], q [X, Y, 7]), where
    q puts the TCP at the resting cube's centre (x, y) with the hand pointing down and its
    fingers closing along y (the yaw, 0 or pi, nearer the default pose). IK (`solve_ik`) is
    warm-started from the neighbouring cell along a serpentine path, so the table stays on
    one IK branch and interpolates smoothly. Cached per MJCF: about 0.5 s of MuJoCo C."""
    m = mujoco.MjModel.from_xml_path(os.path.join(ASSETS, xml))
    home = m.key("home").qpos.copy()
    z = float(m.geom("cube").size[2])
    xs = np.linspace(FrankaLift.CUBE_LOW[0], FrankaLift.CUBE_HIGH[0], cells[0])
    ys = np.linspace(FrankaLift.CUBE_LOW[1], FrankaLift.CUBE_HIGH[1], cells[1])
    centre = np.array([xs[len(xs) // 2], ys[0], z])
    down = [np.asarray(quat_from_euler_xyz(0.0, np.pi, yaw)) for yaw in (0.0, np.pi)]
    first = [solve_ik(m, home, centre, quat) for quat in down]
    quat = down[int(np.argmin([np.abs(q - home[:ARM_DOF]).sum() + 1e3 * (pe + oe) for q, pe, oe in first]))]
    q = np.zeros((len(xs), len(ys), ARM_DOF))
    qpos = home.copy()
    for j, y in enumerate(ys):
        order = range(len(xs)) if j % 2 == 0 else reversed(range(len(xs)))
        for i in order:
            arm, pos_err, orient_err = solve_ik(m, qpos, np.array([xs[i], y, z]), quat)
            if pos_err > 1e-4 or orient_err > 1e-3:
                raise RuntimeError(
                    f"pre-grasp IK failed at cube ({xs[i]:.3f}, {y:.3f}): {pos_err:.2g} m, {orient_err:.2g} rad"
                )
            q[i, j] = arm
            qpos[:ARM_DOF] = arm
    return xs, ys, q


def is_held(
    pad_dist: jax.Array,
    left_pad: jax.Array,
    right_pad: jax.Array,
    cube_pos: jax.Array,
    width: jax.Array,
    max_gap: jax.Array,
) -> jax.Array:
    """1.0 [] where the cube is held: both finger pads touch it (`pad_dist` [2], each pad's
    nearest contact distance to the cube, m, <= 0), or the pads are closed on it: the pad
    centres `left_pad`, `right_pad` [3] at most `max_gap` (m) apart, and the cube's centre
    `cube_pos` [3] between them (nearer their midpoint along the axis joining them than half
    their gap, and nearer that axis than `width`, m). An open hand around the cube holds nothing."""
    axis = right_pad - left_pad
    gap = jnp.linalg.norm(axis)
    offset = cube_pos - 0.5 * (left_pad + right_pad)
    along = offset @ axis / gap
    between = (jnp.abs(along) < 0.5 * gap) & (jnp.linalg.norm(offset - along * axis / gap) < width) & (gap <= max_gap)
    return (jnp.all(pad_dist <= 0.0) | between).astype(jnp.float32)


def _uniform(key: jax.Array, low: tuple[float, ...], high: tuple[float, ...]) -> jax.Array:
    """Uniform sample [len(low)] from the box [low, high]."""
    return jax.random.uniform(key, (len(low),), minval=jnp.array(low), maxval=jnp.array(high))


class _Franka(MjxTask):
    """Shared model ids, arm action mapping, curriculum and target rendering."""

    CURRICULUM: Mapping[str, float] = {}
    CURRICULUM_STEPS: int = 0
    TRACED = MjxTask.TRACED + ("curriculum", "curriculum_steps", "success_distance")
    SUCCESS_DISTANCE: float = 0.0

    def __init__(
        self,
        curriculum: bool = False,
        curriculum_steps: float | None = None,
        actuators: str = "panda",
        success_distance: float | None = None,
        **kwargs: Any,
    ):
        """curriculum: scale the CURRICULUM terms once an env has taken `curriculum_steps`
        steps (default CURRICULUM_STEPS, Isaac Lab's); success_distance (m, default
        SUCCESS_DISTANCE): the position error under which an episode's end counts as a success."""
        if actuators not in ARM_ACTUATORS:
            raise ValueError(f"env option 'actuators' = {actuators!r} is invalid; allowed: {sorted(ARM_ACTUATORS)}")
        self.actuators = actuators
        super().__init__(**kwargs)
        self.curriculum = bool_option("curriculum", curriculum)
        self.curriculum_steps = (
            float(self.CURRICULUM_STEPS)
            if curriculum_steps is None
            else number_option("curriculum_steps", curriculum_steps, lambda x: x >= 0, "env steps >= 0")
        )
        self.success_distance = (
            self.SUCCESS_DISTANCE
            if success_distance is None
            else number_option("success_distance", success_distance, lambda x: x > 0, "metres > 0")
        )
        m = self.mj_model
        self._tcp = m.site("tcp").id
        self._hand = m.body("hand").id
        self._target = int(m.body("target").mocapid[0])
        self._qpos0 = jnp.asarray(m.key("home").qpos, dtype=jnp.float32)
        self._q0 = self._qpos0[:ARM_DOF]
        self._arm_range = jnp.asarray(m.jnt_range[:ARM_DOF], dtype=jnp.float32)

    def options(self) -> dict[str, Any]:
        return {
            **super().options(),
            "curriculum": self.curriculum,
            "curriculum_steps": self.curriculum_steps,
            "actuators": self.actuators,
            "success_distance": self.success_distance,
        }

    def _load_model(self) -> mujoco.MjModel:
        """The scene's MJCF with the arm servos of the `actuators` option (ARM_ACTUATORS)."""
        m = super()._load_model()
        servos = ARM_ACTUATORS[self.actuators]
        if servos is not None:
            for i in range(1, ARM_DOF + 1):  # a position servo: force = kp (q* - q) - kv qdot
                a = m.actuator(f"joint{i}").id
                m.actuator_gainprm[a, 0], m.actuator_biasprm[a, 1:3] = servos.kp, (-servos.kp, -servos.kv)
            if not servos.gravity_compensation:
                m.body_gravcomp[m.body_gravcomp > 0] = 0.0  # the robot's bodies (the MJCF sets gravcomp="1")
        return m

    def substep(self, model: mjx.Model, data: mjx.Data) -> mjx.Data:
        """mjx.step with the arm's joint speeds clamped to JOINT_SPEED_LIMITS. The step's
        integration q' = q + v' dt is redone for the arm's hinges (qpos index = dof index)
        with the clamped v', so the joints really move no faster than the limits."""
        q_before = data.qpos[:ARM_DOF]
        data = mjx.step(model, data)
        limit = jnp.asarray(JOINT_SPEED_LIMITS, data.qvel.dtype)
        v = jnp.clip(data.qvel[:ARM_DOF], -limit, limit)
        return data.replace(
            qvel=data.qvel.at[:ARM_DOF].set(v), qpos=data.qpos.at[:ARM_DOF].set(q_before + v * model.opt.timestep)
        )

    def arm_targets(self, action: jax.Array) -> jax.Array:
        """Servo targets [7] = q_default + 0.5 * action[:7]."""
        return self._q0 + ACTION_SCALE * action[:ARM_DOF]

    def curriculum_terms(self, terms: dict[str, jax.Array], info: Mapping[str, Any]) -> dict[str, jax.Array]:
        """Terms with the curriculum factors applied once curriculum is on and the env's
        total_steps >= curriculum_steps (both may be traced)."""
        active = jnp.logical_and(self.curriculum, info.get("total_steps", 0.0) >= self.curriculum_steps)
        return {k: v * jnp.where(active, self.CURRICULUM.get(k, 1.0), 1.0) for k, v in terms.items()}

    def _prepare_render(self, mj_data: mujoco.MjData, state: State, index: int) -> None:
        mj_data.mocap_pos[self._target] = np.asarray(state.info["target_pos"][index])
        if "target_quat" in state.info:
            mj_data.mocap_quat[self._target] = np.asarray(state.info["target_quat"][index])


class FrankaReach(_Franka):
    XML = "franka_reach.xml"
    PARAMS = {}
    REWARD_WEIGHTS = {
        "end_effector_pos_track": -0.2,
        "end_effector_pos_track_fine": 0.1,
        "end_effector_orientation_track": -0.1,
        "end_effector_orientation_track_fine": 0.0,  # not in Isaac Lab's table: opt in by its weight
        "action_rate": -1e-4,
        "joint_vel": -1e-4,
    }
    EPISODE_SECONDS = 12.0
    CURVE_METRICS = ("success", "pos_error")
    n_substeps = 2  # 1/60 s physics, 1/30 s control
    CURRICULUM = {"action_rate": 50.0, "joint_vel": 10.0}
    CURRICULUM_STEPS = 4_500
    TARGET_LOW = (0.35, -0.2, 0.15)
    TARGET_HIGH = (0.65, 0.2, 0.5)
    RESAMPLE_SECONDS = 4.0
    SUCCESS_DISTANCE = REACH_SUCCESS[0]
    TRACED = _Franka.TRACED + ("target_quat_flip_yaw", "success_angle", "fine_width", "orientation_fine_width")

    def __init__(
        self,
        target_quat_flip_yaw: float = np.pi,
        observe_pose_error: bool = False,
        success_angle: float = REACH_SUCCESS[1],
        observe_branch: bool = False,
        fine_width: float = 0.1,
        orientation_fine_width: float = 0.1,
        **kwargs: Any,
    ):
        """target_quat_flip_yaw (rad, in [-pi, pi]): a target orientation is q or -q alike, and
        the policy observes -quat_from_euler_xyz(0, pi, yaw) for target yaws >= it, so the
        observed quaternion jumps there and nowhere else (not at the wrap from +pi to -pi).
        The default pi is Isaac Lab's sign, which jumps at yaw +-pi, next to the default pose's
        hand yaw (-3.08). Joint 7 spans 5.8 of the 2 pi rad of yaw, so a policy must switch IK
        branches somewhere; a jump in its input where the switch is feasible lets a smooth
        policy make it (`experiments.reach_feasibility --flip-scan` measures where).

        observe_pose_error: the observation also holds the TCP's pose error, target position
        minus TCP position [3] and the rotation vector turning the hand into the target
        orientation (`quat_error`) [3], both in the base frame (34 in all): the error the
        reward measures, instead of a policy's own forward kinematics of q.

        success_angle (rad): with success_distance, the orientation error under which the
        hand counts as on target (default REACH_SUCCESS).

        observe_branch: the observation also holds what decides the IK branch the arm needs,
        which the sign-flipped quaternion only hints at: the target yaw as (sin, cos), smooth
        over the whole circle, and joint 7's distances to its stops [4] (where the reach
        policies miss, joint 7 has run into its stop: docs/lab/reach_joint7_stops.md).

        fine_width (m), orientation_fine_width (rad): the widths of the fine terms,
        1 - tanh(distance / fine_width) and 1 - tanh(angle / orientation_fine_width) (Isaac
        Lab's 0.1 for the position term; the orientation one is ours, default 0.1)."""
        flip_yaw = number_option(
            "target_quat_flip_yaw", target_quat_flip_yaw, lambda x: -np.pi <= x <= np.pi, "a yaw in [-pi, pi] rad"
        )
        super().__init__(**kwargs)
        self.target_quat_flip_yaw = flip_yaw
        self.observe_pose_error = bool_option("observe_pose_error", observe_pose_error)
        self.observe_branch = bool_option("observe_branch", observe_branch)
        self.success_angle = number_option("success_angle", success_angle, lambda x: x > 0, "radians > 0")
        self.fine_width = number_option("fine_width", fine_width, lambda x: x > 0, "metres > 0")
        self.orientation_fine_width = number_option(
            "orientation_fine_width", orientation_fine_width, lambda x: x > 0, "radians > 0"
        )

    def options(self) -> dict[str, Any]:
        return {
            **super().options(),
            "target_quat_flip_yaw": self.target_quat_flip_yaw,
            "observe_pose_error": self.observe_pose_error,
            "success_angle": self.success_angle,
            "observe_branch": self.observe_branch,
            "fine_width": self.fine_width,
            "orientation_fine_width": self.orientation_fine_width,
        }

    @property
    def action_size(self) -> int:
        return ARM_DOF

    def target_quat(self, yaw: jax.Array) -> jax.Array:
        """Target orientation (wxyz) [4] of roll 0, pitch pi and `yaw` [] in [-pi, pi], its sign
        flipped from `target_quat_flip_yaw` on."""
        quat = quat_from_euler_xyz(0.0, jnp.pi, yaw)
        return jnp.where(yaw >= self.target_quat_flip_yaw, -quat, quat)

    def sample_target(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Target position [3] and orientation (wxyz) [4] in the base frame."""
        k_pos, k_yaw = jax.random.split(key)
        yaw = jax.random.uniform(k_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
        return _uniform(k_pos, self.TARGET_LOW, self.TARGET_HIGH), self.target_quat(yaw)

    def _obs(self, data: mjx.Data, info: Mapping[str, jax.Array]) -> jax.Array:
        """Observation [28], +6 with observe_pose_error, +4 with observe_branch (layout in the
        module docstring)."""
        parts = [
            data.qpos[:ARM_DOF] - self._q0,
            data.qvel[:ARM_DOF],
            info["target_pos"],
            info["target_quat"],
            info["last_action"],
        ]
        if self.observe_pose_error:
            parts += [
                info["target_pos"] - data.site_xpos[self._tcp],
                quat_error(info["target_quat"], data.xquat[self._hand]),
            ]
        if self.observe_branch:
            q7, (low, high) = data.qpos[ARM_DOF - 1], self._arm_range[ARM_DOF - 1]
            parts += [jnp.stack([*target_yaw_sin_cos(info["target_quat"]), q7 - low, high - q7])]
        return jnp.concatenate(parts)

    def _reset(self, key, model, params) -> State:
        k_q, k_target, k_next = jax.random.split(key, 3)
        q = self._q0 * jax.random.uniform(k_q, (ARM_DOF,), minval=0.5, maxval=1.5)
        q = jnp.clip(q, self._arm_range[:, 0], self._arm_range[:, 1])
        data = mjx.make_data(model).replace(qpos=self._qpos0.at[:ARM_DOF].set(q))
        if self.observe_pose_error:  # the first observation's TCP pose
            data = mjx.kinematics(model, data)
        target_pos, target_quat = self.sample_target(k_target)
        info = {
            "rng": k_next,
            "target_pos": target_pos,
            "target_quat": target_quat,
            "command_time_left": jnp.asarray(self.RESAMPLE_SECONDS),
            "last_action": jnp.zeros(ARM_DOF),
        }
        zero = jnp.zeros(())
        metrics = {"pos_error": zero, "orient_error": zero, "success": zero}
        return State(data, self._obs(data, info), zero, zero, metrics, info)

    def reward_terms(
        self, tcp_pos, tcp_quat, target_pos, target_quat, action, last_action, arm_qvel
    ) -> dict[str, jax.Array]:
        """Unweighted terms from TCP pose [3], [4], target pose [3], [4], actions [7] and arm qdot [7]."""
        dist = jnp.linalg.norm(tcp_pos - target_pos)
        angle = quat_angle(tcp_quat, target_quat)
        return {
            "end_effector_pos_track": dist,
            "end_effector_pos_track_fine": 1.0 - jnp.tanh(dist / self.fine_width),
            "end_effector_orientation_track": angle,
            "end_effector_orientation_track_fine": 1.0 - jnp.tanh(angle / self.orientation_fine_width),
            "action_rate": jnp.sum(jnp.square(action - last_action)),
            "joint_vel": jnp.sum(jnp.square(arm_qvel)),
        }

    def _step(self, state: State, action, model) -> State:
        ctrl = jnp.concatenate([self.arm_targets(action), jnp.array([FINGER_OPEN])])
        data = self.physics_step(model, state.pipeline_state, ctrl)
        info = state.info
        terms = self.reward_terms(
            data.site_xpos[self._tcp],
            data.xquat[self._hand],
            info["target_pos"],
            info["target_quat"],
            action,
            info["last_action"],
            data.qvel[:ARM_DOF],
        )
        pos_err = terms["end_effector_pos_track"]
        orient_err = terms["end_effector_orientation_track"]
        metrics = {
            "pos_error": pos_err,
            "orient_error": orient_err,
            "success": ((pos_err < self.success_distance) & (orient_err < self.success_angle)).astype(jnp.float32),
        }
        reward = self.reward(self.curriculum_terms(terms, info), scale=self.dt)

        # The command is resampled after the reward, as Isaac Lab's command manager does.
        rng, k_target = jax.random.split(info["rng"])
        time_left = info["command_time_left"] - self.dt
        resample = time_left < 0.5 * self.dt  # float32 timer: half a step of slack
        new_pos, new_quat = self.sample_target(k_target)
        info = {
            **info,
            "rng": rng,
            "target_pos": jnp.where(resample, new_pos, info["target_pos"]),
            "target_quat": jnp.where(resample, new_quat, info["target_quat"]),
            "command_time_left": jnp.where(resample, self.RESAMPLE_SECONDS, time_left),
            "last_action": action,
        }
        return state.replace(
            pipeline_state=data,
            obs=self._obs(data, info),
            reward=reward,
            done=jnp.zeros(()),
            metrics=metrics,
            info=info,
        )


class FrankaLift(_Franka):
    XML = "franka_lift.xml"
    PARAMS = {}
    REWARD_WEIGHTS = {
        "reaching_object": 1.0,
        "lifting_object": 15.0,
        "obj_goal_track": 16.0,
        "obj_goal_track_fine": 5.0,
        "action_rate": -1e-4,
        "joint_vel": -1e-4,
        "cube_speed_unheld": 0.0,  # not in Isaac Lab's table: opt in by its weight
    }
    EPISODE_SECONDS = 5.0
    CURVE_METRICS = ("success", "lifted")
    n_substeps = 2  # 0.01 s physics, 0.02 s control
    CURRICULUM = {"action_rate": 1000.0, "joint_vel": 1000.0}
    CURRICULUM_STEPS = 10_000
    ROBOT_DOF = 9  # 7 arm + 2 finger joints
    CUBE_LOW = (0.4, -0.25)
    CUBE_HIGH = (0.6, 0.25)
    TARGET_LOW = (0.4, -0.25, 0.25)
    TARGET_HIGH = (0.6, 0.25, 0.5)
    FALL_Z = -0.05  # cube z below this (table top minus 5 cm) terminates
    # drop_termination: the cube must stay in this box (m, base frame): the spawn and target
    # region widened by 0.3 m, its floor FALL_Z
    WORKSPACE_LOW = (0.1, -0.55, FALL_Z)
    WORKSPACE_HIGH = (0.9, 0.55, 0.8)
    SUCCESS_DISTANCE = 0.05
    TRACED = _Franka.TRACED + (
        "lift_height",
        "grasp_gate",
        "pregrasp_fraction",
        "held_gate",
        "held_width",
        "drop_termination",
    )

    GRASP_GEOMS = ("cube", "left_pad", "right_pad")

    def __init__(
        self,
        lift_height: float = 0.04,
        grasp_gate: float = 0.0,
        pregrasp_fraction: float = 0.0,
        grasp_solref: float | None = None,
        held_gate: bool = False,
        held_width: float = 0.01,
        drop_termination: bool = False,
        **kwargs: Any,
    ):
        """grasp_gate (m; 0, the default, is off): the lifting and goal terms pay only once the
        TCP has come within this distance of the cube centre in the episode (a latch, as
        MuJoCo Playground's PandaPickCube gates its lift reward with 0.012 m), so a cube batted
        into the air without a grasp earns nothing. pregrasp_fraction (default 0): the fraction
        of episodes that start at the pre-grasp pose instead of the default pose: the hand
        pointing down with the open fingers around the cube (TCP at the cube centre, by IK,
        `pregrasp_table`). A CPU proxy that asks only whether grasp and lift are learnable.
        grasp_solref (s; None keeps the MJCF's): the contact time constant (solref[0]) of the
        cube and the finger pads, e.g. MuJoCo Playground's 0.01 for a stiffer grasp (MuJoCo
        keeps it >= 2 timesteps: at lift's 0.01 s that is 0.02, so pair it with timestep=0.005).
        held_gate: the lifting and goal terms pay only while the cube is held (`is_held`, with
        held_width in m), so a cube flung into the air earns nothing once it leaves the hand;
        with grasp_gate too, both gates multiply. drop_termination: the episode also ends when
        the cube leaves the WORKSPACE_LOW..WORKSPACE_HIGH box (FALL_Z alone ends it otherwise)."""
        self.held_gate = bool_option("held_gate", held_gate)
        self.held_width = number_option("held_width", held_width, lambda x: x > 0, "metres > 0")
        self.drop_termination = bool_option("drop_termination", drop_termination)
        self.grasp_solref = (
            None
            if grasp_solref is None
            else number_option("grasp_solref", grasp_solref, lambda x: x > 0, "seconds > 0, or None (the MJCF's)")
        )
        super().__init__(**kwargs)
        self.grasp_gate = number_option("grasp_gate", grasp_gate, lambda x: x >= 0, "metres >= 0 (0: off)")
        self.pregrasp_fraction = number_option(
            "pregrasp_fraction", pregrasp_fraction, lambda x: 0 <= x <= 1, "a fraction in [0, 1]"
        )
        self._pregrasp_q = jnp.asarray(pregrasp_table(self.XML)[2], jnp.float32)
        m = self.mj_model
        self.cube_rest_z = float(m.geom("cube").size[2])  # half size above the table top
        highest = self.TARGET_LOW[2] - self.cube_rest_z  # lifted must hold at the lowest target
        self.lift_height = number_option(
            "lift_height",
            lift_height,
            lambda x: 0.0 < x < highest,
            f"(0, {highest:.3g}) m, so that the cube counts as lifted at the lowest target, z = {self.TARGET_LOW[2]} m",
        )
        self._cube = m.body("cube").id
        self._cube_qpos = int(m.jnt_qposadr[m.joint("cube").id])
        self._cube_dof = int(m.jnt_dofadr[m.joint("cube").id])
        self._pads = (m.geom("left_pad").id, m.geom("right_pad").id)
        self._pad_cube_pairs = jnp.array([sorted((pad, m.geom("cube").id)) for pad in self._pads])  # [2, 2]
        # pad centres closed on the cube: its width plus one pad's thickness (each pad's half on either side)
        self._closed_gap = 2 * float(m.geom("cube").size[1]) + 2 * float(m.geom("left_pad").size[1])

    def options(self) -> dict[str, Any]:
        return {
            **super().options(),
            "lift_height": self.lift_height,
            "grasp_gate": self.grasp_gate,
            "pregrasp_fraction": self.pregrasp_fraction,
            "grasp_solref": self.grasp_solref,
            "held_gate": self.held_gate,
            "held_width": self.held_width,
            "drop_termination": self.drop_termination,
        }

    def _load_model(self) -> mujoco.MjModel:
        """The arm's model (`_Franka._load_model`) with the grasp_solref option on the grasp's geoms."""
        m = super()._load_model()
        if self.grasp_solref is not None:
            for name in self.GRASP_GEOMS:
                m.geom_solref[m.geom(name).id, 0] = self.grasp_solref
        return m

    def sample_cube(self, key: jax.Array) -> jax.Array:
        """Cube spawn position [3] resting on the table."""
        return jnp.concatenate([_uniform(key, self.CUBE_LOW, self.CUBE_HIGH), jnp.array([self.cube_rest_z])])

    def sample_target(self, key: jax.Array) -> jax.Array:
        """Goal position [3] for the cube, base frame."""
        return _uniform(key, self.TARGET_LOW, self.TARGET_HIGH)

    def _obs(self, data: mjx.Data, info: Mapping[str, jax.Array]) -> jax.Array:
        """Observation [32] (layout in the module docstring)."""
        n, c = self.ROBOT_DOF, self._cube_qpos
        return jnp.concatenate(
            [
                data.qpos[:n] - self._qpos0[:n],
                data.qvel[:n],
                data.qpos[c : c + 3],
                info["target_pos"],
                info["last_action"],
            ]
        )

    def pregrasp_arm(self, cube_xy: jax.Array) -> jax.Array:
        """Arm joints [7] of the pre-grasp pose over a cube at `cube_xy` [2] (in the spawn
        range): bilinear interpolation of `pregrasp_table`'s IK solutions."""
        q = self._pregrasp_q  # [X, Y, 7] over CUBE_LOW..CUBE_HIGH
        low, high = jnp.array(self.CUBE_LOW), jnp.array(self.CUBE_HIGH)
        cells = jnp.array(q.shape[:2]) - 1
        u = jnp.clip((cube_xy - low) / (high - low), 0.0, 1.0) * cells
        i = jnp.minimum(jnp.floor(u).astype(jnp.int32), cells - 1)
        f = u - i
        (i0, j0), (i1, j1) = i, i + 1
        return (1 - f[0]) * ((1 - f[1]) * q[i0, j0] + f[1] * q[i0, j1]) + f[0] * (
            (1 - f[1]) * q[i1, j0] + f[1] * q[i1, j1]
        )

    def _reset(self, key, model, params) -> State:
        k_cube, k_target, k_pre = jax.random.split(key, 3)
        c = self._cube_qpos
        cube = self.sample_cube(k_cube)
        pregrasp = jax.random.uniform(k_pre) < self.pregrasp_fraction
        arm = jnp.where(pregrasp, self.pregrasp_arm(cube[:2]), self._q0)
        qpos = self._qpos0.at[c : c + 3].set(cube).at[:ARM_DOF].set(arm)
        data = mjx.make_data(model).replace(qpos=qpos)
        info = {
            "target_pos": self.sample_target(k_target),
            "last_action": jnp.zeros(self.action_size),
            "reached": jnp.zeros(()),
        }
        zero = jnp.zeros(())
        metrics = {"lifted": zero, "cube_target_dist": zero, "success": zero, "held": zero}
        return State(data, self._obs(data, info), zero, zero, metrics, info)

    def pad_cube_dist(self, data: mjx.Data) -> jax.Array:
        """Each finger pad's (left, right) nearest contact distance to the cube [2] (m; <= 0
        touches), from the contacts MJX found at the start of the last substep."""
        contact = data._impl.contact
        is_pair = jnp.all(jnp.sort(contact.geom, axis=-1)[None] == self._pad_cube_pairs[:, None], axis=-1)  # [2, ncon]
        return jnp.min(jnp.where(is_pair, contact.dist, jnp.inf), axis=-1)

    def held(self, data: mjx.Data) -> jax.Array:
        """`is_held` [] of the cube in `data`, with the kinematics and contacts of the last substep's start."""
        left, right = self._pads
        return is_held(
            self.pad_cube_dist(data),
            data.geom_xpos[left],
            data.geom_xpos[right],
            data.xpos[self._cube],
            self.held_width,
            self._closed_gap + self.held_width,
        )

    def terminated(self, cube_pos: jax.Array) -> jax.Array:
        """1.0 [] where the episode ends with the cube at `cube_pos` [3]: below FALL_Z, or with
        drop_termination anywhere outside the WORKSPACE box."""
        outside = jnp.any(cube_pos < jnp.array(self.WORKSPACE_LOW)) | jnp.any(cube_pos > jnp.array(self.WORKSPACE_HIGH))
        return jnp.where(self.drop_termination, outside, cube_pos[2] < self.FALL_Z).astype(jnp.float32)

    def is_lifted(self, cube_pos: jax.Array) -> jax.Array:
        """1.0 where the cube [3] is raised more than lift_height above its resting height."""
        return (cube_pos[2] > self.cube_rest_z + self.lift_height).astype(jnp.float32)

    def reach_latch(self, reached: jax.Array, tcp_pos: jax.Array, cube_pos: jax.Array) -> jax.Array:
        """The grasp gate's latch []: 1.0 once the TCP [3] has been within grasp_gate of the cube [3]."""
        return jnp.maximum(reached, (jnp.linalg.norm(tcp_pos - cube_pos) < self.grasp_gate).astype(jnp.float32))

    def reward_terms(
        self, tcp_pos, cube_pos, target_pos, action, last_action, qvel, reached=1.0, held=1.0, cube_vel=(0.0, 0.0, 0.0)
    ) -> dict[str, jax.Array]:
        """Unweighted terms from TCP [3], cube [3], target [3], actions [8], robot qdot [9], the
        grasp gate's latch `reached` [], `held` [] (`is_held`) and the cube's linear velocity
        [3] (the lifting and goal terms pay only where each gate is off or its value is 1)."""
        lifted = (
            self.is_lifted(cube_pos)
            * jnp.where(self.grasp_gate > 0, reached, 1.0)
            * jnp.where(self.held_gate, held, 1.0)
        )
        goal_dist = jnp.linalg.norm(cube_pos - target_pos)
        return {
            "reaching_object": 1.0 - jnp.tanh(jnp.linalg.norm(tcp_pos - cube_pos) / 0.1),
            "lifting_object": lifted,
            "obj_goal_track": lifted * (1.0 - jnp.tanh(goal_dist / 0.3)),
            "obj_goal_track_fine": lifted * (1.0 - jnp.tanh(goal_dist / 0.05)),
            "action_rate": jnp.sum(jnp.square(action - last_action)),
            "joint_vel": jnp.sum(jnp.square(qvel)),
            "cube_speed_unheld": (1.0 - held) * jnp.linalg.norm(jnp.asarray(cube_vel)),
        }

    def _step(self, state: State, action, model) -> State:
        gripper = jnp.where(action[ARM_DOF] < 0.0, 0.0, FINGER_OPEN)
        ctrl = jnp.concatenate([self.arm_targets(action), gripper[None]])
        data = self.physics_step(model, state.pipeline_state, ctrl)
        info = state.info
        cube_pos, tcp_pos = data.xpos[self._cube], data.site_xpos[self._tcp]
        reached = self.reach_latch(info["reached"], tcp_pos, cube_pos)
        held = self.held(data)
        terms = self.reward_terms(
            tcp_pos,
            cube_pos,
            info["target_pos"],
            action,
            info["last_action"],
            data.qvel[: self.ROBOT_DOF],
            reached,
            held,
            data.qvel[self._cube_dof : self._cube_dof + 3],
        )
        goal_dist = jnp.linalg.norm(cube_pos - info["target_pos"])
        metrics = {
            "lifted": self.is_lifted(cube_pos),
            "cube_target_dist": goal_dist,
            "success": (goal_dist < self.success_distance).astype(jnp.float32),
            "held": held,
        }
        done = self.terminated(data.qpos[self._cube_qpos : self._cube_qpos + 3])
        info = {**info, "last_action": action, "reached": reached}
        return state.replace(
            pipeline_state=data,
            obs=self._obs(data, info),
            reward=self.reward(self.curriculum_terms(terms, info), scale=self.dt),
            done=done,
            metrics=metrics,
            info=info,
        )

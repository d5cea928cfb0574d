"""Planar biped walker from the Unity report ("walk as far as possible in 20 s").

Model (`assets/biped.xml`). A walker2d-like biped in the x-z plane: a 0.4 m torso
capsule with a head sphere on top (together `torso_mass`, 10 kg by default), and two
legs of thigh (0.45 m, 4 kg), shin (0.5 m, 3 kg) and foot (0.2 m capsule, 2 kg) on
hip, knee and ankle hinges driven by torque motors (+-100 N m hips and knees, +-60 N m
ankles). Root: slide x, slide z (qpos[1] = absolute torso-centre height), hinge y.
Every body geom touches the floor, nothing else (15 contact points, no self-collision).
Physics 0.005 s x 5 substeps = 0.025 s control period; Newton solver with 4
iterations / 4 line-search steps, implicit Euler damping disabled.

Parameters. `torso_mass` (kg) sets body_mass/body_inertia of the torso body;
`leg_length` scales thigh and shin (child body positions, capsule half-lengths and
positions, centres of mass and transverse inertias; masses stay). Standing heights
follow analytically: torso centre at foot_radius + hip_offset + leg_length * 0.95 m
(1.21 m at scale 1), head centre 0.32 m above it (1.53 m at scale 1).

Observation [17 (+2 with observe_params)]:
  [0] torso height minus its standing height (m), [1] torso angle (rad, positive
  leaning back), [2:8] hip, knee, ankle angles right then left (rad), [8:10] torso
  x, z velocity (m/s), [10] torso angular velocity / 10, [11:17] joint velocities / 10
  (rad/s / 10).
Action [6]: motor commands in [-1, 1] (hip, knee, ankle right then left; torque / gear).
Reward (x dt) = 1.0 * forward_velocity + 1.0 * alive - 1e-3 * ctrl_cost, where
forward_velocity is the torso's mean x velocity over the control step (so with
only that term the return is the distance walked), alive is 1 while the head is
above the fall threshold (the walker2d-style bonus that makes falling costly) and
ctrl_cost = |a|^2.
Gait terms, weight 0 by default (the report's reward; preset `biped_gait` weighs them):
  cop_centered: the centre of pressure (the normal-force-weighted x of every floor
    contact, from MJX's contact forces) in the middle of the support interval of the
    feet on the floor: 1 at its centre, falling linearly to 0 at its edge; 0 in flight
    (the report's "ideal zero-moment-point position");
  mechanical_power: sum |tau * qdot| over the six motors (W; the report's "penalise
    high torque", as energy);
  torso_upright: cos(torso angle) (DMC walker's upright);
  speed_in_band: 1 while the torso's x velocity is in [target_speed_low,
    target_speed_high], falling linearly to 0 over speed_margin outside (DMC's tolerance);
  foot_air_time: at each touchdown, the foot's time in the air minus air_time_target
    (s; legged_gym's feet_air_time: rewards steps longer than the target, one leg at a time).
A foot is on the floor while its contacts carry more than FOOT_CONTACT_N of normal force.
Reset: standing straight with the feet on the floor (for the episode's leg length),
uniform noise +-0.005 on qpos and qvel; the reset pipeline_state holds qpos/qvel only
(its kinematics are computed by the first step).
Termination: with fall_detection, once the head centre drops below
fall_height_fraction x its standing height (for the episode's leg length).
Metrics: distance (torso x minus its start), time_upright (s spent with the head
above the threshold; the episode time when fall detection is on), fell (1 on a step
with the head below the threshold), and the gait so far in the episode: mean_speed
(m/s), flight / single_support / double_support (fractions of time with 0 / 1 / 2
feet on the floor), cadence (touchdowns per s), stride_length (m per two
touchdowns), pitch_range (max - min torso angle, rad), torque_rms (N m, over
motors and time), contact_symmetry (min / max of the two feet's floor times; 1 is
symmetric, 0 when a foot never lands).
"""

from __future__ import annotations

from typing import Any, Mapping

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx
from mujoco.mjx._src.support import contact_force_dim  # MJX's decoding of the contact forces

from envs.base import MjxTask, Param, bool_option, number_option

QPOS_NOISE = 0.005
QVEL_NOISE = 0.005
ANGVEL_SCALE = 0.1  # rad/s -> O(1) observation
FOOT_CONTACT_N = 1.0  # N of normal force over a foot's contacts that counts it on the floor
GAIT_METRICS = (
    "mean_speed",
    "flight",
    "single_support",
    "double_support",
    "cadence",
    "stride_length",
    "pitch_range",
    "torque_rms",
    "contact_symmetry",
)


class Biped(MjxTask):
    XML = "biped.xml"
    PARAMS = {
        "torso_mass": Param(default=10.0, nominal=(5.0, 20.0), unit="kg"),
        "leg_length": Param(default=1.0, nominal=(0.8, 1.2), unit="x"),
    }
    REWARD_WEIGHTS = {
        "forward_velocity": 1.0,
        "alive": 1.0,
        "ctrl_cost": -1e-3,
        "cop_centered": 0.0,
        "mechanical_power": 0.0,
        "torso_upright": 0.0,
        "speed_in_band": 0.0,
        "foot_air_time": 0.0,
    }
    EPISODE_SECONDS = 20.0
    RENDER_CAMERA = "track"
    CURVE_METRICS = ("distance", "fell")
    n_substeps = 5  # 0.005 s physics, 0.025 s control
    TRACED = MjxTask.TRACED + (
        "fall_detection",
        "fall_height_fraction",
        "target_speed_low",
        "target_speed_high",
        "speed_margin",
        "air_time_target",
    )

    def __init__(
        self,
        fall_detection: bool = True,
        fall_height_fraction: float = 0.5,
        target_speed_low: float = 0.8,
        target_speed_high: float = 1.5,
        speed_margin: float = 1.0,
        air_time_target: float = 0.3,
        **kwargs: Any,
    ):
        """fall_detection, fall_height_fraction: see the module docstring; target_speed_low,
        target_speed_high (m/s), speed_margin (m/s): speed_in_band's band and its fall-off;
        air_time_target (s): foot_air_time's break-even time in the air."""
        super().__init__(**kwargs)
        self.fall_detection = bool_option("fall_detection", fall_detection)
        self.fall_height_fraction = number_option(
            "fall_height_fraction",
            fall_height_fraction,
            lambda x: 0.0 < x < 1.0,
            "a fraction in (0, 1) of the standing torso height",
        )
        finite = lambda x: abs(x) < float("inf")
        self.target_speed_low = number_option("target_speed_low", target_speed_low, finite, "a finite speed (m/s)")
        self.target_speed_high = number_option(
            "target_speed_high",
            target_speed_high,
            lambda x: finite(x) and x >= self.target_speed_low,
            f"a finite speed (m/s) >= target_speed_low ({self.target_speed_low:g})",
        )
        self.speed_margin = number_option("speed_margin", speed_margin, lambda x: finite(x) and x > 0, "m/s > 0")
        self.air_time_target = number_option(
            "air_time_target", air_time_target, lambda x: finite(x) and x >= 0, "s >= 0"
        )
        m = self.mj_model
        body, geom = (lambda n: m.body(n).id), (lambda n: m.geom(n).id)
        self._torso = body("torso")
        self._head = geom("head")
        self._torso_mass0 = float(m.body_mass[self._torso])
        self._torso_inertia0 = jnp.asarray(m.body_inertia[self._torso])
        self._torso_ancestry = jnp.array([0, self._torso])  # subtrees holding the torso
        # Scaled by leg_length: shin and foot frames (at thigh / shin length below
        # their parent), thigh and shin capsules, and thigh and shin inertial frames.
        self._leg_children = jnp.array([body(n) for n in ("shin_r", "foot_r", "shin_l", "foot_l")])
        self._leg_bodies = jnp.array([body(n) for n in ("thigh_r", "shin_r", "thigh_l", "shin_l")])
        self._leg_geoms = jnp.array([geom(n) for n in ("thigh_r", "shin_r", "thigh_l", "shin_l")])
        self._child_pos0 = jnp.asarray(m.body_pos[self._leg_children])
        self._leg_ipos0 = jnp.asarray(m.body_ipos[self._leg_bodies])
        self._leg_inertia0 = jnp.asarray(m.body_inertia[self._leg_bodies])
        self._leg_geom_pos0 = jnp.asarray(m.geom_pos[self._leg_geoms])
        self._leg_half0 = jnp.asarray(m.geom_size[self._leg_geoms, 1])
        # Standing geometry at leg_length 1 (the XML): torso centre = foot radius (the
        # foot capsule's axis is at ankle height) + hip offset + thigh + shin; head
        # centre a fixed offset above the torso centre.
        self._leg0 = float(-m.body_pos[body("shin_r"), 2] - m.body_pos[body("foot_r"), 2])
        self._root_base = float(m.geom_size[geom("foot_r"), 0] - m.body_pos[body("thigh_r"), 2])
        self._head_offset = float(m.geom_pos[self._head, 2])
        self._feet = jnp.array([geom("foot_r"), geom("foot_l")])
        self._motor_dofs = jnp.asarray(m.jnt_dofadr[m.actuator_trnid[:, 0]])  # each motor's joint velocity index

    def options(self) -> dict[str, Any]:
        return {
            **super().options(),
            "fall_detection": self.fall_detection,
            "fall_height_fraction": self.fall_height_fraction,
            "target_speed_low": self.target_speed_low,
            "target_speed_high": self.target_speed_high,
            "speed_margin": self.speed_margin,
            "air_time_target": self.air_time_target,
        }

    # ----------------------------------------------------------- geometry
    def standing_root_height(self, leg_length: jax.Array) -> jax.Array:
        """Torso-centre height (m) standing straight with feet on the floor, scalar."""
        return self._root_base + self._leg0 * leg_length

    def standing_head_height(self, leg_length: jax.Array) -> jax.Array:
        """Head-centre height (m) standing straight with feet on the floor, scalar."""
        return self.standing_root_height(leg_length) + self._head_offset

    def _apply_params(self, model: mjx.Model, params: Mapping[str, jax.Array]) -> mjx.Model:
        """Model with torso_mass and leg_length (scalars, may be traced) written in."""
        mass, scale = params["torso_mass"], params["leg_length"]
        torso, legs, geoms = self._torso, self._leg_bodies, self._leg_geoms
        # Transverse (x, y) inertia of a rod grows with length^2; the axial one stays.
        inertia_scale = jnp.stack([scale**2, scale**2, jnp.ones_like(scale)])
        return model.replace(
            body_mass=model.body_mass.at[torso].set(mass),
            body_subtreemass=model.body_subtreemass.at[self._torso_ancestry].add(mass - self._torso_mass0),
            body_inertia=model.body_inertia.at[torso]
            .set(self._torso_inertia0 * mass / self._torso_mass0)
            .at[legs]
            .set(self._leg_inertia0 * inertia_scale),
            body_pos=model.body_pos.at[self._leg_children].set(self._child_pos0 * scale),
            body_ipos=model.body_ipos.at[legs].set(self._leg_ipos0 * scale),
            geom_pos=model.geom_pos.at[geoms].set(self._leg_geom_pos0 * scale),
            geom_size=model.geom_size.at[geoms, 1].set(self._leg_half0 * scale),
        )

    # -------------------------------------------------------------- task
    def _obs(self, data: mjx.Data, leg_length: jax.Array) -> jax.Array:
        """Observation [17], see the module docstring."""
        qpos, qvel = data.qpos, data.qvel
        height = qpos[1:2] - self.standing_root_height(leg_length)
        return jnp.concatenate([height, qpos[2:], qvel[:2], qvel[2:] * ANGVEL_SCALE])

    def _reset(self, key: jax.Array, model: mjx.Model, params: Mapping[str, jax.Array]) -> State:
        """Standing pose with noise; info {x0, time_upright}, scalars."""
        k_pos, k_vel = jax.random.split(key)
        nq, nv = self.mj_model.nq, self.mj_model.nv
        qpos = model.qpos0.at[1].set(self.standing_root_height(params["leg_length"]))
        qpos = qpos + jax.random.uniform(k_pos, (nq,), minval=-QPOS_NOISE, maxval=QPOS_NOISE)
        qvel = jax.random.uniform(k_vel, (nv,), minval=-QVEL_NOISE, maxval=QVEL_NOISE)
        data = mjx.make_data(model).replace(qpos=qpos, qvel=qvel)
        zero = jnp.zeros(())
        metrics = {"distance": zero, "time_upright": zero, "fell": zero, **{k: zero for k in GAIT_METRICS}}
        info = {"x0": qpos[0], "time_upright": zero, "air_time": jnp.zeros(2), "gait": self._gait_start(qpos[2])}
        return State(data, self._obs(data, params["leg_length"]), zero, zero, metrics, info)

    # -------------------------------------------------------------- gait
    def ground_contacts(self, model: mjx.Model, data: mjx.Data) -> dict[str, jax.Array]:
        """The floor's push on the biped, from the contacts and forces MJX found in the last
        substep: `cop` [] the centre of pressure's x (m; the normal-force-weighted contact x,
        nan-free: 0 without contact), `support` [2] the (min, max) x of the feet's loaded
        contacts (0 without), `feet` [2] right, left foot on the floor (float 0/1), `total` []
        the whole normal force (N)."""
        contact = data._impl.contact
        force, index = contact_force_dim(model, data, 3)  # every biped contact is condim 3
        normal = jnp.zeros(contact.dist.shape[0]).at[index].set(force[:, 0])  # [ncon] N
        x = contact.pos[:, 0]
        total = normal.sum()
        cop = jnp.where(total > 0, (normal * x).sum() / jnp.where(total > 0, total, 1.0), 0.0)
        on_foot = jnp.any(contact.geom[:, None, :] == self._feet[None, :, None], axis=-1)  # [ncon, 2]
        foot_force = (normal[:, None] * on_foot).sum(0)  # [2]
        loaded = jnp.any(on_foot, axis=-1) & (normal > 0)
        lo = jnp.min(jnp.where(loaded, x, jnp.inf))
        hi = jnp.max(jnp.where(loaded, x, -jnp.inf))
        support = jnp.where(jnp.any(loaded), jnp.stack([lo, hi]), 0.0)
        return {
            "cop": cop,
            "support": support,
            "feet": (foot_force > FOOT_CONTACT_N).astype(jnp.float32),
            "total": total,
        }

    def gait_terms(
        self,
        ground: Mapping[str, jax.Array],
        speed: jax.Array,
        pitch: jax.Array,
        torque: jax.Array,
        joint_speed: jax.Array,
        air_time: jax.Array,
    ) -> tuple[dict[str, jax.Array], jax.Array, jax.Array]:
        """The gait reward terms (see the module docstring) from `ground_contacts`, the torso's x
        speed and angle [], the motor torques and joint speeds [6], and each foot's time in the
        air before this step [2]. Returns (terms, touchdown [2], air_time after this step [2])."""
        lo, hi = ground["support"][0], ground["support"][1]
        half = jnp.maximum(0.5 * (hi - lo), 1e-3)
        on_floor = (ground["feet"].sum() > 0) & (ground["total"] > 0)
        centred = jnp.clip(1.0 - jnp.abs(ground["cop"] - 0.5 * (lo + hi)) / half, 0.0, 1.0)
        below = jnp.maximum(self.target_speed_low - speed, 0.0)
        above = jnp.maximum(speed - self.target_speed_high, 0.0)
        air = air_time + self.dt
        touchdown = ground["feet"] * (air_time > 0)
        terms = {
            "cop_centered": jnp.where(on_floor, centred, 0.0),
            "mechanical_power": jnp.sum(jnp.abs(torque * joint_speed)),
            "torso_upright": jnp.cos(pitch),
            "speed_in_band": jnp.clip(1.0 - (below + above) / self.speed_margin, 0.0, 1.0),
            "foot_air_time": jnp.sum(touchdown * (air - self.air_time_target)),
        }
        return terms, touchdown, air * (1.0 - ground["feet"])

    def _gait_start(self, pitch: jax.Array) -> dict[str, jax.Array]:
        zero = jnp.zeros(())
        return {
            "time": zero,
            "support_time": jnp.zeros(3),
            "contact_time": jnp.zeros(2),
            "touchdowns": zero,
            "pitch_min": pitch,
            "pitch_max": pitch,
            "torque_sq": zero,
        }

    def gait_metrics(
        self,
        gait: Mapping[str, jax.Array],
        feet: jax.Array,
        touchdown: jax.Array,
        pitch: jax.Array,
        torque: jax.Array,
        distance: jax.Array,
    ) -> tuple[dict[str, jax.Array], dict[str, jax.Array]]:
        """The episode's gait sums after one more step (feet [2] on the floor, touchdown [2],
        pitch [], torque [6]) and the metrics they give (see the module docstring)."""
        dt = self.dt
        g = {
            "time": gait["time"] + dt,
            "support_time": gait["support_time"] + dt * jax.nn.one_hot(feet.sum().astype(jnp.int32), 3),
            "contact_time": gait["contact_time"] + dt * feet,
            "touchdowns": gait["touchdowns"] + touchdown.sum(),
            "pitch_min": jnp.minimum(gait["pitch_min"], pitch),
            "pitch_max": jnp.maximum(gait["pitch_max"], pitch),
            "torque_sq": gait["torque_sq"] + dt * jnp.mean(torque**2),
        }
        longer = jnp.max(g["contact_time"])
        metrics = {
            "mean_speed": distance / g["time"],
            "flight": g["support_time"][0] / g["time"],
            "single_support": g["support_time"][1] / g["time"],
            "double_support": g["support_time"][2] / g["time"],
            "cadence": g["touchdowns"] / g["time"],
            "stride_length": distance / jnp.maximum(g["touchdowns"] / 2.0, 1.0),
            "pitch_range": g["pitch_max"] - g["pitch_min"],
            "torque_rms": jnp.sqrt(g["torque_sq"] / g["time"]),
            "contact_symmetry": jnp.where(
                longer > 0, jnp.min(g["contact_time"]) / jnp.where(longer > 0, longer, 1.0), 0.0
            ),
        }
        return g, metrics

    def _step(self, state: State, action: jax.Array, model: mjx.Model) -> State:
        """One control step with action [6]; reward, done and metrics are scalars."""
        action = jnp.clip(action, -1.0, 1.0)
        data = self.physics_step(model, state.pipeline_state, action)
        leg_length = state.info["params"]["leg_length"]
        threshold = self.fall_height_fraction * self.standing_head_height(leg_length)
        fell = (data.geom_xpos[self._head, 2] < threshold).astype(jnp.float32)
        speed = (data.qpos[0] - state.pipeline_state.qpos[0]) / self.dt
        torque, joint_speed = data.actuator_force, data.qvel[self._motor_dofs]
        ground = self.ground_contacts(model, data)
        gait, touchdown, air_time = self.gait_terms(
            ground, speed, data.qpos[2], torque, joint_speed, state.info["air_time"]
        )
        terms = {"forward_velocity": speed, "alive": 1.0 - fell, "ctrl_cost": jnp.sum(action**2), **gait}
        time_upright = state.info["time_upright"] + self.dt * (1.0 - fell)
        distance = data.qpos[0] - state.info["x0"]
        gait_sums, gait_metrics = self.gait_metrics(
            state.info["gait"], ground["feet"], touchdown, data.qpos[2], torque, distance
        )
        metrics = {"distance": distance, "time_upright": time_upright, "fell": fell, **gait_metrics}
        info = {**state.info, "time_upright": time_upright, "air_time": air_time, "gait": gait_sums}
        return state.replace(
            pipeline_state=data,
            obs=self._obs(data, leg_length),
            reward=self.reward(terms, scale=self.dt),
            done=jnp.where(self.fall_detection, fell, 0.0),
            metrics=metrics,
            info=info,
        )

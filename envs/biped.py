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
Reset: standing straight with the feet on the floor (for the episode's leg length),
uniform noise +-0.005 on qpos and qvel; the reset pipeline_state holds qpos/qvel only
(its kinematics are computed by the first step).
Termination: with fall_detection, once the head centre drops below
fall_height_fraction x its standing height (for the episode's leg length).
Metrics: distance (torso x minus its start), time_upright (s spent with the head
above the threshold; the episode time when fall detection is on), fell (1 on a step
with the head below the threshold).
"""
from __future__ import annotations

from typing import Any, Mapping

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from envs.base import MjxTask, Param, bool_option, number_option

QPOS_NOISE = 0.005
QVEL_NOISE = 0.005
ANGVEL_SCALE = 0.1  # rad/s -> O(1) observation


class Biped(MjxTask):
    XML = "biped.xml"
    PARAMS = {
        "torso_mass": Param(default=10.0, nominal=(5.0, 20.0), unit="kg"),
        "leg_length": Param(default=1.0, nominal=(0.8, 1.2), unit="x"),
    }
    REWARD_WEIGHTS = {"forward_velocity": 1.0, "alive": 1.0, "ctrl_cost": -1e-3}
    EPISODE_SECONDS = 20.0
    RENDER_CAMERA = "track"
    CURVE_METRICS = ("distance", "fell")
    n_substeps = 5  # 0.005 s physics, 0.025 s control
    TRACED = MjxTask.TRACED + ("fall_detection", "fall_height_fraction")

    def __init__(self, fall_detection: bool = True, fall_height_fraction: float = 0.5, **kwargs: Any):
        super().__init__(**kwargs)
        self.fall_detection = bool_option("fall_detection", fall_detection)
        self.fall_height_fraction = number_option("fall_height_fraction", fall_height_fraction, lambda x: 0.0 < x < 1.0,
                                                  "a fraction in (0, 1) of the standing torso height")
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

    def options(self) -> dict[str, Any]:
        return {
            **super().options(),
            "fall_detection": self.fall_detection,
            "fall_height_fraction": self.fall_height_fraction,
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
        metrics = {"distance": zero, "time_upright": zero, "fell": zero}
        info = {"x0": qpos[0], "time_upright": zero}
        return State(data, self._obs(data, params["leg_length"]), zero, zero, metrics, info)

    def _step(self, state: State, action: jax.Array, model: mjx.Model) -> State:
        """One control step with action [6]; reward, done and metrics are scalars."""
        action = jnp.clip(action, -1.0, 1.0)
        data = self.physics_step(model, state.pipeline_state, action)
        leg_length = state.info["params"]["leg_length"]
        threshold = self.fall_height_fraction * self.standing_head_height(leg_length)
        fell = (data.geom_xpos[self._head, 2] < threshold).astype(jnp.float32)
        terms = {
            "forward_velocity": (data.qpos[0] - state.pipeline_state.qpos[0]) / self.dt,
            "alive": 1.0 - fell,
            "ctrl_cost": jnp.sum(action**2),
        }
        time_upright = state.info["time_upright"] + self.dt * (1.0 - fell)
        metrics = {"distance": data.qpos[0] - state.info["x0"], "time_upright": time_upright, "fell": fell}
        info = {**state.info, "time_upright": time_upright}
        return state.replace(
            pipeline_state=data,
            obs=self._obs(data, leg_length),
            reward=self.reward(terms, scale=self.dt),
            done=jnp.where(self.fall_detection, fell, 0.0),
            metrics=metrics,
            info=info,
        )

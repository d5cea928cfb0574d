"""Swing-up pendulum from the Unity report ("sway as fast and as high as possible").

Physics. A point bob of mass m hangs at l = 0.5 m below a hinge driven by a motor
limited to |tau| <= tau_max = 1.0 N m. Gravity's torque on the bob is m g l sin(theta),
largest (m g l) with the rod horizontal. The *lift threshold* is tau_max = m g l, i.e.
m* = tau_max / (g l) = 0.204 kg:

* m = 0.1 kg: m g l = 0.49 N m < tau_max, so the motor can carry the bob over the top
  almost directly (quasi-statically, with torque to spare).
* m = 1.0 kg: m g l = 4.9 N m, so the motor can only hold the bob up to
  asin(1 / 4.9) = 11.8 degrees and must pump energy over several swings: reaching
  the top needs 2 m g l = 9.8 J, while one swing of amplitude A adds at most 4 A tau_max.

theta = 0 is hanging down. The episode terminates (success) once |theta| >= pi, i.e.
the bob passes over the top; otherwise the wrapper's time limit (20 s) ends it.

Observation [3 (+1 with observe_params)]: cos(theta), sin(theta), theta_dot / 8.
Action [1]: motor command in [-1, 1] (torque / tau_max).
Reward (x dt) = 1.0 * height + 0.1 * swing_speed + 1.5 * over_top, where
height = (1 - cos theta) / 2 in [0, 1], swing_speed = |theta_dot| / 8.86 (8.86 rad/s is
the speed at the bottom after falling from the top) and over_top is, on the step the
bob passes the top, the number of control steps left in the episode (0 otherwise).
So passing the top at time t pays 1.5 (20 - t): more than swaying on could still earn,
and a faster swing-up always has the higher return.
Metrics: reset_time_s (time since episode start; at the final step, time to reach
the top or the time limit), success (passed the top), height.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from envs.base import MjxTask, Param

GRAVITY = 9.81
LENGTH = 0.5
TORQUE_LIMIT = 1.0
OMEGA_REF = float((4 * GRAVITY / LENGTH) ** 0.5)  # 8.86 rad/s


class Pendulum(MjxTask):
    XML = "pendulum.xml"
    PARAMS = {"mass": Param(default=0.1, nominal=(0.1, 1.0), unit="kg")}
    REWARD_WEIGHTS = {"height": 1.0, "swing_speed": 0.1, "over_top": 1.5}
    EPISODE_SECONDS = 20.0
    RENDER_CAMERA = "front"
    CURVE_METRICS = ("reset_time_s", "success")
    n_substeps = 5  # 0.01 s physics, 0.05 s control

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._bob = self.mj_model.body("bob").id
        self._bob_mass0 = float(self.mj_model.body_mass[self._bob])
        self._bob_inertia0 = jnp.asarray(self.mj_model.body_inertia[self._bob])

    def _apply_params(self, model: mjx.Model, params) -> mjx.Model:
        mass = params["mass"]
        return model.replace(
            body_mass=model.body_mass.at[self._bob].set(mass),
            body_inertia=model.body_inertia.at[self._bob].set(self._bob_inertia0 * mass / self._bob_mass0),
        )

    def _obs(self, data: mjx.Data) -> jax.Array:
        theta, theta_dot = data.qpos[0], data.qvel[0]
        return jnp.stack([jnp.cos(theta), jnp.sin(theta), theta_dot / 8.0])

    def _reset(self, key, model, params) -> State:
        k_pos, k_vel = jax.random.split(key)
        data = mjx.make_data(model).replace(
            qpos=jax.random.uniform(k_pos, (1,), minval=-0.1, maxval=0.1),
            qvel=jax.random.uniform(k_vel, (1,), minval=-0.1, maxval=0.1),
        )
        zero = jnp.zeros(())
        metrics = {"reset_time_s": zero, "success": zero, "height": self.reward_terms(data, zero)["height"]}
        return State(data, self._obs(data), zero, zero, metrics, {"time": zero})

    def passed_top(self, data: mjx.Data) -> jax.Array:
        """1.0 once the unwrapped hinge angle reaches +-pi (bob over the top), else 0.0."""
        return (jnp.abs(data.qpos[0]) >= jnp.pi).astype(jnp.float32)

    def reward_terms(self, data: mjx.Data, time: jax.Array) -> dict[str, jax.Array]:
        """Named reward terms at `data`, `time` seconds into the episode."""
        theta, theta_dot = data.qpos[0], data.qvel[0]
        steps_left = jnp.maximum(self.episode_seconds - time, 0.0) / self.dt
        return {
            "height": (1.0 - jnp.cos(theta)) / 2.0,
            "swing_speed": jnp.abs(theta_dot) / OMEGA_REF,
            "over_top": self.passed_top(data) * steps_left,
        }

    def _step(self, state: State, action, model) -> State:
        data = self.physics_step(model, state.pipeline_state, jnp.clip(action, -1.0, 1.0))
        time = state.info["time"] + self.dt
        terms = self.reward_terms(data, time)
        over = self.passed_top(data)
        metrics = {"reset_time_s": time, "success": over, "height": terms["height"]}
        info = {**state.info, "time": time}
        return state.replace(
            pipeline_state=data,
            obs=self._obs(data),
            reward=self.reward(terms, scale=self.dt),
            done=over,
            metrics=metrics,
            info=info,
        )

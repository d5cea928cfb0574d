"""Base class for single-instance MJX tasks on Brax's `Env`/`State` contract.

A task is a small class: an MJCF file, a reset, a step, named reward terms and a
weight table. Physical parameters (masses, lengths) are declared once in `PARAMS`
and can be fixed, randomised per episode, and optionally shown to the policy.

Batching (`jax.vmap`), time limits and auto-reset live in `envs.wrappers`, so that
Brax's own wrappers and `ppo.train` can also drive the raw task.
"""
from __future__ import annotations

import copy
import dataclasses
import os
from typing import Any, Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

ASSETS = os.path.join(os.path.dirname(__file__), "assets")


@dataclasses.dataclass(frozen=True)
class Param:
    """A physical parameter of a task.

    default: value used when nothing is configured.
    nominal: (low, high) used to normalise the observed value to [-1, 1]; values
      outside it (extrapolation) map outside [-1, 1]. It does not restrict sampling.
    """

    default: float
    nominal: tuple[float, float]
    unit: str = ""


def number_option(name: str, value: Any, ok: Callable[[float], bool], allowed: str) -> float:
    """`value` as a float, or a ValueError naming the option and its allowed values."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not ok(number):  # NaN fails every comparison
        raise ValueError(f"env option {name!r} = {value!r} is invalid; allowed: {allowed}")
    return number


def parse_param(name: str, value: Any) -> tuple[float, float]:
    """A fixed value `v` or a range `(low, high)` of positive numbers -> (low, high), low <= high."""
    if isinstance(value, str):
        parts = [p for p in value.replace(":", ",").split(",") if p]
        value = tuple(parts) if len(parts) > 1 else (parts[0] if parts else value)
    pair = tuple(value) if isinstance(value, Sequence) and not isinstance(value, str) else (value, value)
    if len(pair) != 2:
        raise ValueError(f"env parameter {name!r} = {value!r} is invalid; allowed: a number or a (low, high) pair")
    low, high = (number_option(name, v, lambda x: x > 0, "a positive number or a (low, high) pair of them") for v in pair)
    if low > high:
        raise ValueError(f"env parameter {name!r}: range low {low} > high {high}")
    return low, high


class MjxTask(Env):
    """One MJX robot task (unbatched). Subclasses define:

    XML: MJCF file name in `envs/assets`, an absolute path, or MJCF text.
    PARAMS: {name: Param} of physical parameters.
    REWARD_WEIGHTS: {term: weight}; reward = reward_scale * sum(weight * term).
    EPISODE_SECONDS: time limit used by `envs.wrappers.wrap`.
    n_substeps: physics steps per action.
    _apply_params(model, params) -> model with params written into it.
    _reset(key, model, params) -> State (obs without the appended params).
    _step(state, action, model) -> State.
    """

    XML: str = ""
    PARAMS: Mapping[str, Param] = {}
    REWARD_WEIGHTS: Mapping[str, float] = {}
    EPISODE_SECONDS: float = 10.0
    RENDER_CAMERA: str | int = -1  # camera name in the MJCF, or -1 for the free camera
    CURVE_METRICS: tuple[str, ...] = ("success",)  # task metrics plotted beside the return
    n_substeps: int = 1

    def __init__(
        self,
        reward_weights: Mapping[str, float] | None = None,
        observe_params: bool = False,
        episode_seconds: float | None = None,
        **params: Any,
    ):
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            raise ValueError(
                f"{type(self).__name__}: unknown option(s) {unknown}; "
                f"parameters are {sorted(self.PARAMS)}, options are "
                "['reward_weights', 'observe_params', 'episode_seconds']"
            )
        weights = dict(self.REWARD_WEIGHTS)
        for term, w in (reward_weights or {}).items():
            if term not in weights:
                raise ValueError(
                    f"{type(self).__name__}: unknown reward term {term!r}; terms are {sorted(weights)}"
                )
            weights[term] = float(w)
        self.reward_weights = weights
        self.observe_params = bool(observe_params)
        self.episode_seconds = (float(self.EPISODE_SECONDS) if episode_seconds is None else
                                number_option("episode_seconds", episode_seconds, lambda x: x > 0, "seconds > 0"))
        self.param_ranges = {
            name: parse_param(name, params.get(name, spec.default)) for name, spec in self.PARAMS.items()
        }
        self.mj_model = self._load_model()
        self.mjx_model = mjx.put_model(self.mj_model)

    # ----------------------------------------------------------------- model
    def _load_model(self) -> mujoco.MjModel:
        """XML is MJCF text, an absolute path, or a file name in envs/assets."""
        if self.XML.lstrip().startswith("<"):
            return mujoco.MjModel.from_xml_string(self.XML)
        return mujoco.MjModel.from_xml_path(self.XML if os.path.isabs(self.XML) else os.path.join(ASSETS, self.XML))

    @property
    def dt(self) -> float:
        """Control period in seconds (physics timestep x substeps)."""
        return float(self.mj_model.opt.timestep) * self.n_substeps

    @property
    def episode_length(self) -> int:
        """Time limit in control steps."""
        return int(round(self.episode_seconds / self.dt))

    def options(self) -> dict[str, Any]:
        """The constructor options that rebuild this env (stored in run configs)."""
        return {
            "reward_weights": dict(self.reward_weights),
            "observe_params": self.observe_params,
            "episode_seconds": self.episode_seconds,
            **{k: (lo if lo == hi else [lo, hi]) for k, (lo, hi) in self.param_ranges.items()},
        }

    def _apply_params(self, model: mjx.Model, params: Mapping[str, jax.Array]) -> mjx.Model:
        return model

    def sample_params(self, key: jax.Array) -> dict[str, jax.Array]:
        """Draw each parameter uniformly from its configured (low, high)."""
        keys = jax.random.split(key, max(len(self.param_ranges), 1))
        return {
            name: jax.random.uniform(k, (), minval=lo, maxval=hi)
            for k, (name, (lo, hi)) in zip(keys, self.param_ranges.items())
        }

    def model_for(self, params: Mapping[str, jax.Array]) -> mjx.Model:
        """The MJX model with this episode's physical parameters written in."""
        return self._apply_params(self.mjx_model, params)

    def observed_params(self, params: Mapping[str, jax.Array]) -> jax.Array:
        """Parameters normalised by their nominal range to [-1, 1], shape [P]."""
        vals = []
        for name, spec in self.PARAMS.items():
            lo, hi = spec.nominal
            vals.append(2.0 * (params[name] - lo) / (hi - lo) - 1.0)
        return jnp.stack(vals) if vals else jnp.zeros((0,))

    def _with_params_obs(self, state: State) -> State:
        if not self.observe_params:
            return state
        obs = jnp.concatenate([state.obs, self.observed_params(state.info["params"])])
        return state.replace(obs=obs)

    # --------------------------------------------------------- Env contract
    def reset(self, rng: jax.Array, params: Mapping[str, jax.Array] | None = None) -> State:
        """New episode; physical `params` are sampled from their ranges unless given
        (e.g. to evaluate many pinned values in one vmapped program)."""
        key_params, key_task = jax.random.split(rng)
        params = self.sample_params(key_params) if params is None else dict(params)
        state = self._reset(key_task, self.model_for(params), params)
        state.info["params"] = params
        return self._with_params_obs(state)

    def step(self, state: State, action: jax.Array) -> State:
        model = self.model_for(state.info["params"])
        new = self._step(state, action, model)
        # Keep metrics that wrappers added (Brax's EvalWrapper adds "reward").
        return self._with_params_obs(new.replace(metrics={**state.metrics, **new.metrics}))

    @property
    def observation_size(self) -> int:
        return int(jax.eval_shape(self.reset, jax.random.key(0)).obs.shape[-1])

    @property
    def action_size(self) -> int:
        return int(self.mj_model.nu)

    @property
    def backend(self) -> str:
        return "mjx"

    # -------------------------------------------------------------- helpers
    def physics_step(self, model: mjx.Model, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        """`n_substeps` MJX steps with a held control."""
        data = data.replace(ctrl=ctrl)
        return jax.lax.scan(lambda d, _: (self.substep(model, d), None), data, None, length=self.n_substeps)[0]

    def substep(self, model: mjx.Model, data: mjx.Data) -> mjx.Data:
        """One physics step; tasks add per-step constraints MuJoCo lacks (joint speed limits)."""
        return mjx.step(model, data)

    def reward(self, terms: Mapping[str, jax.Array], scale: float = 1.0) -> jax.Array:
        """scale * sum(weight * term) over the weight table; unknown terms are an error."""
        missing = set(self.reward_weights) - set(terms)
        if missing:
            raise KeyError(f"reward terms {sorted(missing)} not computed by {type(self).__name__}")
        return scale * sum(self.reward_weights[k] * terms[k] for k in self.reward_weights)

    # ------------------------------------------------------------ rendering
    def _prepare_render(self, mj_data: mujoco.MjData, state: State, index: int) -> None:
        """Hook: write visual-only state (targets, mocap) for frame `index`."""

    def render(
        self,
        states: State,
        height: int = 240,
        width: int = 320,
        camera: str | int | None = None,
    ) -> np.ndarray:
        """Frames [T, H, W, 3] uint8 of a trajectory of unbatched states stacked on axis 0,
        seen from `camera` (default: the task's RENDER_CAMERA)."""
        camera = self.RENDER_CAMERA if camera is None else camera
        qpos = np.asarray(states.pipeline_state.qpos)
        params = {k: np.asarray(v) for k, v in states.info.get("params", {}).items()}
        mj_model = copy.deepcopy(self.mj_model)  # each frame's physical params are written into this copy
        mj_data = mujoco.MjData(mj_model)
        frames, drawn = [], None
        with mujoco.Renderer(mj_model, height=height, width=width) as renderer:
            for t in range(qpos.shape[0]):
                frame_params = {k: float(v[t]) for k, v in params.items()}
                if frame_params != drawn:  # a new episode may bring new params (auto-reset)
                    self.write_params(mj_model, frame_params)
                    drawn = frame_params
                mj_data.qpos[:] = qpos[t]
                self._prepare_render(mj_data, states, t)
                mujoco.mj_forward(mj_model, mj_data)
                renderer.update_scene(mj_data, camera=camera)
                frames.append(renderer.render().copy())
        return np.stack(frames)

    def write_params(self, mj_model: mujoco.MjModel, params: Mapping[str, float]) -> None:
        """Write physical `params` into a MuJoCo model in place (for rendering and CPU replays):
        every model field `_apply_params` changes is copied from the MJX model it returns."""
        if not params:
            return
        base = self.mjx_model
        applied = self._apply_params(base, {k: jnp.asarray(v, jnp.float32) for k, v in params.items()})
        for field in dataclasses.fields(applied):
            value = getattr(applied, field.name)
            if value is not getattr(base, field.name) and hasattr(mj_model, field.name):
                getattr(mj_model, field.name)[:] = np.asarray(value)

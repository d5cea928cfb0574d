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


# The words a bool may be written as, everywhere (env options, config fields, the command line).
BOOL_WORDS = {"true": True, "on": True, "yes": True, "1": True, "false": False, "off": False, "no": False, "0": False}


def bool_option(name: str, value: Any) -> bool:
    """`value` as a bool (True/False, 1/0 or their words), or a ValueError naming the option."""
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, (int, float)) and value in (0, 1)):
        return bool(value)
    if isinstance(value, str) and value.lower() in BOOL_WORDS:
        return BOOL_WORDS[value.lower()]
    raise ValueError(f"env option {name!r} = {value!r} is invalid; allowed: true or false")


def option_names(cls: type) -> set[str]:
    """Every option name an MjxTask class takes: its constructors' keywords (over the MRO),
    its PARAMS, and reward_weights."""
    import inspect

    names = set(cls.PARAMS)
    for klass in cls.__mro__:
        if "__init__" in vars(klass) and issubclass(klass, MjxTask):
            names |= {p for p in inspect.signature(klass.__init__).parameters if p not in ("self", "kwargs", "params")}
    return names


def parse_param(name: str, value: Any) -> tuple[float, float]:
    """A fixed value `v` or a range `(low, high)` of positive numbers -> (low, high), low <= high."""
    if isinstance(value, str):
        parts = [p for p in value.replace(":", ",").split(",") if p]
        value = tuple(parts) if len(parts) > 1 else (parts[0] if parts else value)
    pair = tuple(value) if isinstance(value, Sequence) and not isinstance(value, str) else (value, value)
    if len(pair) != 2:
        raise ValueError(f"env parameter {name!r} = {value!r} is invalid; allowed: a number or a (low, high) pair")
    low, high = (
        number_option(name, v, lambda x: x > 0, "a positive number or a (low, high) pair of them") for v in pair
    )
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

    # Options whose value leaves the compiled program's structure alone: `bind` replaces
    # these attributes with traced values, so one vmapped program sweeps them (subclasses
    # extend the tuple). "reward_weights" covers every term, "param_ranges" every PARAMS entry.
    TRACED: tuple[str, ...] = ("reward_weights", "param_ranges", "friction_scale", "damping_scale")
    CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}

    def __init__(
        self,
        reward_weights: Mapping[str, float] | None = None,
        observe_params: bool = False,
        episode_seconds: float | None = None,
        friction_scale: float = 1.0,
        damping_scale: float = 1.0,
        timestep: float | None = None,
        substeps: int | None = None,
        solver_iterations: int | None = None,
        ls_iterations: int | None = None,
        cone: str | None = None,
        impratio: float | None = None,
        **params: Any,
    ):
        """Options (`options()` lists them with their values; `TRACED` says which can vary
        inside one program):
        reward_weights: {term: weight} on top of REWARD_WEIGHTS; observe_params: append the
          normalised PARAMS to the observation; episode_seconds: the time limit;
        friction_scale, damping_scale: factors on every geom's friction and every dof's damping;
        timestep, substeps (physics steps per action), solver_iterations, ls_iterations,
          cone ("pyramidal" | "elliptic"), impratio: MuJoCo's options (None keeps the MJCF's);
        **params: each PARAMS entry, a value or a (low, high) range sampled per episode."""
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            raise ValueError(
                f"{type(self).__name__}: unknown option(s) {unknown}; options are {sorted(option_names(type(self)))}"
            )
        weights = dict(self.REWARD_WEIGHTS)
        for term, w in (reward_weights or {}).items():
            if term not in weights:
                raise ValueError(f"{type(self).__name__}: unknown reward term {term!r}; terms are {sorted(weights)}")
            weights[term] = number_option(f"reward_weights.{term}", w, np.isfinite, "a finite number")
        self.reward_weights = weights
        self.observe_params = bool_option("observe_params", observe_params)
        self.episode_seconds = (
            float(self.EPISODE_SECONDS)
            if episode_seconds is None
            else number_option("episode_seconds", episode_seconds, lambda x: x > 0, "seconds > 0")
        )
        self.param_ranges = {
            name: parse_param(name, params.get(name, spec.default)) for name, spec in self.PARAMS.items()
        }
        positive = lambda name, v: number_option(name, v, lambda x: x > 0, "a positive number")
        self.friction_scale = positive("friction_scale", friction_scale)
        self.damping_scale = number_option("damping_scale", damping_scale, lambda x: x >= 0, "a number >= 0")
        if substeps is not None:
            self.n_substeps = int(
                number_option("substeps", substeps, lambda x: x >= 1 and x == int(x), "an integer >= 1")
            )
        self.mj_model = self._load_model()
        opt = self.mj_model.opt
        if timestep is not None:
            opt.timestep = positive("timestep", timestep)
        for name, value in (("solver_iterations", solver_iterations), ("ls_iterations", ls_iterations)):
            if value is not None:
                n = int(number_option(name, value, lambda x: x >= 1 and x == int(x), "an integer >= 1"))
                setattr(opt, "iterations" if name == "solver_iterations" else name, n)
        if cone is not None:
            if cone not in self.CONES:
                raise ValueError(f"env option 'cone' = {cone!r} is invalid; allowed: {sorted(self.CONES)}")
            opt.cone = self.CONES[cone]
        if impratio is not None:
            opt.impratio = number_option("impratio", impratio, lambda x: x >= 1, "a number >= 1")
        # on this process's own device: jax.devices()[0] is process 0's under jax.distributed
        self.mjx_model = mjx.put_model(self.mj_model, device=jax.local_devices()[0])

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
        opt = self.mj_model.opt
        return {
            "reward_weights": dict(self.reward_weights),
            "observe_params": self.observe_params,
            "episode_seconds": self.episode_seconds,
            **{k: (lo if lo == hi else [lo, hi]) for k, (lo, hi) in self.param_ranges.items()},
            "friction_scale": self.friction_scale,
            "damping_scale": self.damping_scale,
            "timestep": float(opt.timestep),
            "substeps": int(self.n_substeps),
            "solver_iterations": int(opt.iterations),
            "ls_iterations": int(opt.ls_iterations),
            "cone": next(name for name, c in self.CONES.items() if int(c) == int(opt.cone)),
            "impratio": float(opt.impratio),
        }

    # ------------------------------------------------------ traced options
    @classmethod
    def is_traced(cls, option: str) -> bool:
        """Whether env option `option` (e.g. "lift_height", "mass", "reward_weights.action_rate")
        can vary inside one compiled program; the others fix its structure (shapes, loop counts)."""
        attr = (
            "reward_weights"
            if option.startswith("reward_weights")
            else "param_ranges"
            if option in cls.PARAMS
            else option
        )
        return attr in cls.TRACED

    def static_options(self) -> dict[str, Any]:
        """The options that fix the compiled program: every point of a grid must share them."""
        return {k: v for k, v in self.options().items() if not self.is_traced(k)}

    def task_params(self) -> dict[str, Any]:
        """This env's TRACED options as a pytree of float32 / bool arrays, for `bind` (and
        for stacking one per grid point: every env of one program gives the same structure)."""

        def leaf(v):
            return np.asarray(v, bool if isinstance(v, bool) else np.float32)

        out = {name: getattr(self, name) for name in self.TRACED}
        out["param_ranges"] = {k: np.asarray(v, np.float32) for k, v in self.param_ranges.items()}
        return jax.tree.map(leaf, out)

    def bind(self, task_params: Mapping[str, Any]) -> "MjxTask":
        """A shallow copy of this env whose TRACED options are `task_params` (as from
        `task_params()`, leaves possibly traced, e.g. one grid point's inside a vmap)."""
        bound = copy.copy(self)
        for name, value in task_params.items():
            if name not in self.TRACED:
                raise ValueError(f"{type(self).__name__}.bind: {name!r} is not a traced option; traced: {self.TRACED}")
            if name == "param_ranges":
                value = {k: (v[0], v[1]) for k, v in value.items()}
            setattr(bound, name, dict(value) if isinstance(value, Mapping) else value)
        return bound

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
        """The MJX model with friction_scale, damping_scale and this episode's physical
        parameters written in."""
        m = self.mjx_model
        m = m.replace(
            geom_friction=m.geom_friction * self.friction_scale, dof_damping=m.dof_damping * self.damping_scale
        )
        return self._apply_params(m, params)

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

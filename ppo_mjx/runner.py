"""Host loop: trains a grid of configs x seeds as one vmapped program, chunk by chunk.

The grid x seed axis is flattened to one batch axis B = points * seeds, sharded across
devices (jax.sharding.Mesh/NamedSharding) when there are several, and split into
sequential memory batches when it does not fit. Between chunks the host only logs
(CSV, TensorBoard, progress) and checkpoints; inside a chunk nothing syncs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

import envs as envs_lib
from ppo_mjx import checkpoint, compile_cache, logs, provenance
from ppo_mjx.config import PPOConfig
from ppo_mjx.train import make_learner


@dataclasses.dataclass
class Experiment:
    """What to train: an env, one config per grid point (same static fields), and seeds.

    `grid` names what varies, {key: [value per point]}: config fields (already applied to
    `configs`) and env options ("lift_height", "mass", "reward_weights.lifting_object"),
    which `point_env_options` puts on top of the shared `env_options`. Traced env options
    vary inside the one program; static ones must be equal at every point (`make_envs`).
    """

    env: str
    configs: list[PPOConfig]
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    env_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    grid: dict[str, list] = dataclasses.field(default_factory=dict)  # field -> value per point
    name: str = ""

    @property
    def labels(self) -> list[str]:
        if not self.grid:
            return [""] * len(self.configs)
        return [",".join(f"{k}={format_value(v[i])}" for k, v in self.grid.items()) for i in range(len(self.configs))]

    @property
    def env_grid(self) -> dict[str, list]:
        """The grid's env options, {key: [value per point]} (the rest are config fields)."""
        return {k: v for k, v in self.grid.items() if not is_config_field(k)}

    def point_env_options(self, point: int) -> dict[str, Any]:
        """Every env option of grid point `point`: the shared ones with the point's on top."""
        options = self.env_options
        for key, values in self.env_grid.items():
            options = envs_lib.merge_options(options, envs_lib.option_override(key, values[point]))
        return options

    def make_envs(self, one_program: bool = True, overrides: dict | None = None) -> list:
        """One env per grid point, built with its options and `overrides` on top (invalid ones
        raise here, before any compile). In `one_program`, every point must share the static
        options, which fix the program's structure."""
        built: dict[str, Any] = {}
        point_envs = []
        for p in range(len(self.configs)):
            options = envs_lib.merge_options(self.point_env_options(p), overrides or {})
            key = json.dumps(options, sort_keys=True, default=str)
            if key not in built:
                built[key] = envs_lib.make(self.env, **options)
            point_envs.append(built[key])
        if not one_program:
            return point_envs
        first = point_envs[0].static_options()
        for p, e in enumerate(point_envs[1:], 1):
            for k, v in e.static_options().items():
                if v != first[k]:
                    raise ValueError(
                        f"env option {k!r} is static ({first[k]!r} at point 0, {v!r} at point {p}): it fixes the "
                        "compiled program's structure and cannot vary inside one; run one program per value "
                        "(experiments.sweep does this). Traced env options: "
                        f"{sorted(n for n in envs_lib.option_names(self.env) if envs_lib.get_class(self.env).is_traced(n))}"
                    )
        return point_envs

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "env": self.env,
            "env_options": self.env_options,
            "seeds": list(self.seeds),
            "grid": self.grid,
            "configs": [c.to_dict() for c in self.configs],
        }

    @classmethod
    def from_json(cls, d: dict) -> "Experiment":
        return cls(
            env=d["env"],
            configs=[PPOConfig.from_dict(c) for c in d["configs"]],
            seeds=d["seeds"],
            env_options=d.get("env_options", {}),
            grid=d.get("grid", {}),
            name=d.get("name", ""),
        )

    @classmethod
    def load(cls, run_dir: str) -> "Experiment":
        """The experiment of a run directory (its config.json), e.g. to resume it."""
        return RunDir(run_dir).experiment()

    def validate(self) -> None:
        if not self.configs:
            raise ValueError("an experiment needs at least one config")
        if not self.seeds:
            raise ValueError("an experiment needs at least one seed")
        for c in self.configs:
            c.validate()
        for c in self.configs[1:]:
            self.configs[0].check_same_static(c)


@dataclasses.dataclass
class Result:
    experiment: Experiment
    metrics: dict[str, np.ndarray]  # name -> [points, seeds, updates]
    states: list  # host copies of the per-batch TrainStates; run b = point * seeds + seed sits
    # in batch b // runs_per_batch at row b % runs_per_batch (padding copies come last)
    split: dict  # how the batch was split across devices and memory batches
    wall_s: float

    def state_of(self, point: int, seed: int = 0):
        """The final TrainState of one grid point and seed (host arrays)."""
        b = point * len(self.experiment.seeds) + seed
        per = self.split["runs_per_batch"]
        return jax.tree.map(lambda x: np.asarray(x[b % per]), self.states[b // per])


def format_value(v) -> str:
    """Grid value as used in labels: 0.99, 0.0003, kl_adaptive, True."""
    return f"{v:g}" if isinstance(v, float) else str(v)


def is_config_field(key: str) -> bool:
    """Whether a grid key names a PPOConfig field (or alias) rather than an env option."""
    try:
        PPOConfig.resolve(key)
        return True
    except ValueError:
        return False


def stack_trees(trees: Sequence[Any]) -> Any:
    """Pytrees of one structure (configs with equal static fields, `task_params()` of one
    env) -> one pytree whose leaves have a leading axis."""
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)


def _put_global(tree, sharding):
    """Host arrays -> arrays sharded over the mesh; each process supplies its own shards, so
    this also works across hosts after jax.distributed.initialize()."""

    def put(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])

    return jax.tree.map(put, tree)


def _gather(tree):
    """Device arrays -> host numpy, all-gathering shards held by other processes."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.device_get(tree)


@dataclasses.dataclass
class _Outputs:
    """Where and how a run writes: run dir, checkpoint cadence, logs."""

    out_dir: str | None
    meta: dict
    checkpoint_every: int | None
    keep: int
    tensorboard: bool
    progress: bool
    curve_metrics: tuple[str, ...]
    checkpoint_minutes: float | None = None

    @property
    def ckpt_dir(self) -> str | None:
        return os.path.join(self.out_dir, "checkpoints") if self.out_dir else None


def is_oom(e: Exception) -> bool:
    """Whether `e` is XLA's out-of-device-memory error."""
    return "RESOURCE_EXHAUSTED" in str(e) or "out of memory" in str(e).lower()


MAX_DEFAULT_CHUNK = 100
DEFAULT_CHECKPOINT_MINUTES = 5.0  # a run with an out_dir checkpoints at least this often
DEFAULT_KEEP = 3  # checkpoints kept


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped a run after checkpointing it; `resume` continues it."""

    def __init__(self, out_dir: str, update: int, total: int, signal_name: str):
        self.out_dir, self.update = out_dir, update
        super().__init__(
            f"{signal_name}: stopped at update {update}/{total} with a checkpoint in {out_dir!r}; resume to continue"
        )


class _StopRequest:
    """While active, SIGINT / SIGTERM set `.signal` instead of killing the run, so the loop can
    finish its chunk and checkpoint; a second SIGINT raises KeyboardInterrupt at once. Only
    in the main thread (signal handlers cannot be set elsewhere); otherwise inert."""

    def __init__(self, active: bool):
        import threading

        self.active = active and threading.current_thread() is threading.main_thread()
        self.signal: str | None = None
        self._old: dict = {}

    def __enter__(self):
        import signal

        if self.active:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        import signal

        if self.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name
        print(f"\n[ppo_mjx] {self.signal}: finishing this chunk, then checkpointing (Ctrl-C again stops at once)")

    def __exit__(self, *exc):
        import signal

        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        return False


def default_chunk(num_updates: int) -> int:
    """Updates per chunk when neither `chunk_updates` nor `checkpoint_every` is given (either
    sets the chunk itself): about 20 chunks, but at most MAX_DEFAULT_CHUNK updates each, since
    the host only logs, checkpoints and checks `max_seconds` between chunks. Balanced: the
    last chunk discards fewer than 20 updates, or fewer than one per chunk on long runs."""
    if num_updates < 1:
        raise ValueError(f"num_updates must be >= 1, got {num_updates}")
    chunks = max(min(20, num_updates), -(-num_updates // MAX_DEFAULT_CHUNK))
    return -(-num_updates // chunks)


def run(
    exp: Experiment,
    out_dir: str | None = None,
    *,
    chunk_updates: int | None = None,
    checkpoint_every: int | None = None,
    keep: int | None = None,
    resume: bool = False,
    max_parallel: int | None = None,
    progress: bool = True,
    tensorboard: bool = True,
    devices: Sequence[jax.Device] | None = None,
    stop_after_chunks: int | None = None,
    max_seconds: float | None = None,
    checkpoint_minutes: float | None = DEFAULT_CHECKPOINT_MINUTES,
) -> Result:
    """Train `exp`; with `out_dir`, write config.json, metrics.csv, TensorBoard events,
    learning_curve.png and checkpoints/: every `checkpoint_every` updates, after the chunk
    that ends `checkpoint_minutes` of wall-clock since the last one (None: no such cadence),
    at the end, and when SIGINT (Ctrl-C) or SIGTERM asks the run to stop: it finishes the
    chunk, checkpoints and raises `Interrupted` (a second Ctrl-C stops at once).

    The last `keep` checkpoints are kept (0: all; None: DEFAULT_KEEP, or the resumed run's).
    `resume=True` continues from the latest intact checkpoint in out_dir/checkpoints, with the
    run's saved checkpoint_every and keep unless others are given.
    `max_parallel` caps how many (point, seed) runs share one program; more are run as
    sequential memory batches (also chosen automatically after an out-of-memory error).
    `stop_after_chunks` stops early (as a kill would), for tests of resumption.
    `max_seconds` stops, with a checkpoint, after the chunk that takes the run's wall-clock
    (the `wall_s` column: seconds since `run` was called, compile included, summed over
    resumed parts) past it; `resume=True` continues from there.
    """
    t_entry = time.time()
    exp.validate()
    checkpoint_every, keep = _run_options(out_dir, resume, checkpoint_every, keep)
    for name, v, low in (
        ("chunk_updates", chunk_updates, 1),
        ("checkpoint_every", checkpoint_every, 1),
        ("keep", keep, 0),
        ("max_parallel", max_parallel, 1),
        ("stop_after_chunks", stop_after_chunks, 1),
        ("max_seconds", max_seconds, 0),
        ("checkpoint_minutes", checkpoint_minutes, 0),
    ):
        if v is not None and not v >= low:
            raise ValueError(f"{name} = {v!r} is invalid; allowed: a number >= {low}, or None")
    cfg0 = exp.configs[0]
    point_envs = exp.make_envs()
    learner = make_learner(point_envs[0], cfg0)
    S, U = len(exp.seeds), cfg0.num_updates
    devices = list(devices or jax.devices())
    meta = _meta(exp, point_envs[0])
    outputs = _Outputs(
        out_dir,
        meta,
        checkpoint_every,
        keep,
        tensorboard,
        progress,
        ("episode_return",) + tuple(point_envs[0].CURVE_METRICS),
        checkpoint_minutes,
    )
    if out_dir:
        RunDir(out_dir).prepare(
            exp,
            meta,
            resume,
            {"checkpoint_every": checkpoint_every, "keep": keep, "checkpoint_minutes": checkpoint_minutes},
            provenance.collect(devices),
        )

    # each run's setting: its config and its env's traced options; runs are (point, seed), seed fastest
    flat_setting = [(exp.configs[b // S], point_envs[b // S].task_params()) for b in range(len(exp.configs) * S)]
    flat_keys = [jax.random.PRNGKey(exp.seeds[b % S]) for b in range(len(flat_setting))]
    # compiled once per signature, or loaded whole from the executable cache by a rerun
    task = compile_cache.task_id(point_envs[0])
    shape = (
        None if task is None else {"config": meta["static_config"], "env": point_envs[0].static_options(), "task": task}
    )
    init_b = compile_cache.Executable(
        jax.vmap(lambda setting, key: learner.init(setting[0], key, setting[1])), "init", shape
    )
    # the chunk length is static, the updates kept of it (`active`) are not: one program per run
    chunk_b = compile_cache.Executable(
        jax.vmap(
            lambda setting, state, n, active: learner.updates(setting[0], state, n, active, setting[1]),
            in_axes=(0, 0, None, None),
        ),
        "chunk",
        shape,
        static_argnums=(2,),
        donate_argnums=(1,),
    )

    per_batch = min(len(flat_setting), max_parallel or len(flat_setting))
    if resume:  # continue with the checkpoint's split so the saved shapes match
        per_batch = checkpoint.load_meta(outputs.ckpt_dir)[1]["split"]["runs_per_batch"]
    while True:
        batch_cfgs, batch_keys, put, split = _memory_batches(flat_setting, flat_keys, per_batch, devices, resume)
        per_batch, n_dev = split["runs_per_batch"], split["devices"]
        abstract_state = init_b.out_shapes(batch_cfgs[0], put(batch_keys[0]))  # one batch's
        _check_state_fits(abstract_state, len(batch_cfgs), devices[:n_dev], cfg0)
        try:
            if resume:
                _, states, saved = checkpoint.restore(
                    outputs.ckpt_dir, "state", [abstract_state] * len(batch_cfgs), expected_meta=meta
                )
                _check_same_experiment(saved.get("experiment"), meta["experiment"], outputs.ckpt_dir)
                states = [put(s) for s in states]
            else:
                states = [init_b(c, put(k)) for c, k in zip(batch_cfgs, batch_keys)]
            done = int(np.asarray(states[0].update.addressable_shards[0].data).reshape(-1)[0])  # every run is at it
            chunk = min(chunk_updates or checkpoint_every or default_chunk(U), U)
            if checkpoint_every:
                chunk = min(chunk, checkpoint_every)
            clock = _Clock(t_entry, RunDir(out_dir).wall_at(done) if resume and out_dir else 0.0, max_seconds)
            return _loop(exp, chunk_b, batch_cfgs, states, split, done, chunk, outputs, stop_after_chunks, clock)
        except Exception as e:  # noqa: BLE001 - only out-of-memory is handled
            if not is_oom(e) or per_batch <= n_dev:
                raise
            per_batch = max(n_dev, per_batch // 2)
            print(f"[ppo_mjx] out of device memory: retrying with {per_batch} runs per program")


def _run_options(out_dir: str | None, resume: bool, checkpoint_every: int | None, keep: int | None) -> tuple:
    """(checkpoint_every, keep) of a run: as given; on resume, the run's saved ones where not
    given; keep DEFAULT_KEEP when neither says."""
    if resume and out_dir:
        saved = RunDir(out_dir).run_options()
        checkpoint_every = saved.get("checkpoint_every") if checkpoint_every is None else checkpoint_every
        if keep is None and "keep" in saved:
            keep = saved["keep"] or 0  # runs saved before 0 meant "all" stored null
    return checkpoint_every, DEFAULT_KEEP if keep is None else keep


def _meta(exp: Experiment, env) -> dict:
    """What a checkpoint records of its run (and a resume must match): the env's sizes, the
    grid's shape, the static config and every point's config and env options."""
    cfg0 = exp.configs[0]
    return {
        "env": exp.env,
        "obs_size": int(env.observation_size),
        "action_size": int(env.action_size),
        "num_points": len(exp.configs),
        "num_seeds": len(exp.seeds),
        "static_config": {
            f: list(v) if isinstance(v := getattr(cfg0, f), tuple) else v for f in PPOConfig.static_fields()
        },
        "experiment": json.loads(json.dumps(exp.to_json())),
    }


def _memory_batches(flat_setting: list, flat_keys: list, per_batch: int, devices: list, resume: bool):
    """The B runs cut into memory batches of `per_batch` (a multiple of the devices used; the
    last padded with copies of the last run), each sharded over the devices along its run axis.
    -> (stacked settings per batch, stacked PRNG keys per batch, put (tree -> sharded), split)."""
    B = len(flat_setting)
    n_dev = min(len(devices), per_batch)
    if resume and per_batch % n_dev:
        n_dev = 1
    per_batch = math.ceil(per_batch / n_dev) * n_dev
    num_batches = math.ceil(B / per_batch)
    slots = np.minimum(np.arange(num_batches * per_batch), B - 1)
    mesh = jax.sharding.Mesh(np.array(devices[:n_dev]), ("batch",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    put = lambda tree: _put_global(tree, sharding)
    batches = [slots[k * per_batch : (k + 1) * per_batch] for k in range(num_batches)]
    batch_cfgs = [put(stack_trees([flat_setting[i] for i in idx])) for idx in batches]
    batch_keys = [jnp.stack([flat_keys[i] for i in idx]) for idx in batches]
    split = {
        "runs": B,
        "devices": n_dev,
        "memory_batches": num_batches,
        "runs_per_batch": per_batch,
        "padded_runs": int(len(slots) - B),
    }
    return batch_cfgs, batch_keys, put, split


def device_memory_bytes(device: jax.Device) -> int | None:
    """What `device` can hold: an accelerator's allocator limit, the host's RAM for a CPU."""
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def _check_state_fits(abstract_state, num_batches: int, devices: Sequence[jax.Device], cfg: PPOConfig) -> None:
    """Refuse, before anything is allocated, a run whose training state alone (env states,
    parameters, optimiser; every memory batch is held at once) exceeds its devices' memory:
    e.g. --num-envs 1000000000 would otherwise hang in allocation. The program's temporary
    buffers come on top; running out of those is caught as XLA's out-of-memory error."""
    need = num_batches * sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(abstract_state))
    limit = device_memory_bytes(devices[0])
    if limit is not None and need > limit * len(devices):
        raise ValueError(
            f"config field 'num_envs' = {cfg.num_envs} is too large: the training state alone needs "
            f"{need / 2**30:,.1f} GiB, the {len(devices)} device(s) hold {limit * len(devices) / 2**30:,.1f} GiB; "
            "allowed: fewer envs or grid points (or more devices)"
        )


def _differences(saved: Any, current: Any, path: str = "") -> list[str]:
    """Where two JSON trees differ, as "path: checkpoint X, this run Y" lines."""
    if isinstance(saved, dict) and isinstance(current, dict):
        return [
            d
            for k in sorted(set(saved) | set(current), key=str)
            for d in _differences(saved.get(k), current.get(k), f"{path}.{k}" if path else str(k))
        ]
    if isinstance(saved, list) and isinstance(current, list) and len(saved) == len(current):
        return [d for i, (a, b) in enumerate(zip(saved, current)) for d in _differences(a, b, f"{path}[{i}]")]
    return [] if saved == current else [f"{path}: checkpoint {saved!r}, this run {current!r}"]


def _check_same_experiment(saved: dict | None, current: dict, ckpt_dir: str) -> None:
    """A resume must continue the checkpoint's own experiment: refuse, naming each field, a
    config.json edited since (checkpoints written before the experiment was stored pass)."""
    diffs = _differences(saved, current) if saved is not None else []
    if diffs:
        more = f" (and {len(diffs) - 8} more)" if len(diffs) > 8 else ""
        raise checkpoint.CheckpointError(
            f"the experiment to resume differs from the one checkpointed in {ckpt_dir!r}: "
            + "; ".join(diffs[:8])
            + more
            + ". Resume it unchanged, or start a new --out"
        )


@dataclasses.dataclass
class _Clock:
    """The run's wall-clock: `offset` seconds from earlier parts plus time since `t_entry`."""

    t_entry: float
    offset: float
    max_seconds: float | None

    def now(self) -> float:
        return self.offset + time.time() - self.t_entry

    def out_of_time(self) -> bool:
        """Process 0's verdict on every host, so that all processes stop at the same chunk."""
        late = self.max_seconds is not None and self.now() >= self.max_seconds
        if self.max_seconds is not None and jax.process_count() > 1:
            from jax.experimental import multihost_utils

            late = bool(multihost_utils.broadcast_one_to_all(np.asarray(late)))
        return late


@dataclasses.dataclass(frozen=True)
class RunDir:
    """A run directory as `run` writes it: config.json (the experiment, its meta and run
    options), metrics.csv, checkpoints/, tb/ (a sweep adds summary.json). Every reader of a
    run (resume, evaluate, load_policy, acceptance, sweeps) goes through it."""

    path: str
    FILES = ("config.json", "checkpoints", "metrics.csv", "summary.json")  # any of them: a run is there

    @property
    def config_path(self) -> str:
        return os.path.join(self.path, "config.json")

    @property
    def checkpoints(self) -> str:
        return os.path.join(self.path, "checkpoints")

    def holds_run(self) -> bool:
        """Whether it holds a run or a sweep's outputs (which no new run may overwrite)."""
        return any(os.path.exists(os.path.join(self.path, f)) for f in self.FILES)

    def refuse_existing(self) -> None:
        """FileExistsError if it holds a run: nothing already written is replaced."""
        if self.holds_run():
            raise FileExistsError(
                f"{self.path!r} already holds a run; continue it with --resume, or choose another --out"
            )

    def config(self) -> dict:
        """config.json as written (a CheckpointError if there is none: not a run directory)."""
        if not os.path.exists(self.config_path):
            raise checkpoint.CheckpointError(f"{self.path!r} is not a run directory (no config.json)")
        with open(self.config_path) as f:
            return json.load(f)

    def experiment(self) -> "Experiment":
        return Experiment.from_json(self.config())

    def run_options(self) -> dict:
        """The checkpoint cadence the run was started with ({} if none, or it predates them)."""
        return self.config().get("run_options", {}) if os.path.exists(self.config_path) else {}

    def checkpoint_steps(self) -> list[int]:
        """Steps (updates done) of the complete checkpoints, ascending."""
        return checkpoint.all_steps(self.checkpoints)

    def wall_at(self, update: int) -> float:
        """wall_s logged at `update` (0 when there is no such row), so a resumed run's clock goes on."""
        path = os.path.join(self.path, "metrics.csv")
        if not os.path.exists(path):
            return 0.0
        walls = [r.get("wall_s", 0.0) for r in logs.read_rows(path) if r["update"] == update]
        walls = [w for w in walls if np.isfinite(w)]  # NaN in rows logged before the column existed
        return float(max(walls)) if walls else 0.0

    def prepare(self, exp: "Experiment", meta: dict, resume: bool, run_options: dict, made: dict) -> None:
        """Check a run to resume is there, or write a new run's config.json (with `made`, its
        provenance) into an empty place."""
        if resume:
            if not (os.path.exists(self.config_path) or os.path.isdir(self.checkpoints)):
                raise checkpoint.CheckpointError(f"nothing to resume in {self.path!r}: no config.json or checkpoints/")
            checkpoint.latest_step(self.checkpoints)
            return
        self.refuse_existing()
        os.makedirs(self.path, exist_ok=True)
        with open(self.config_path, "w") as f:
            json.dump(
                {
                    **exp.to_json(),
                    "meta": meta,
                    "labels": exp.labels,
                    "point_env_options": [exp.point_env_options(p) for p in range(len(exp.configs))],
                    "num_updates": exp.configs[0].num_updates,
                    "run_options": run_options,
                    "provenance": made,
                },
                f,
                indent=2,
            )


def _loop(
    exp: Experiment,
    chunk_b,
    batch_cfgs,
    states,
    split: dict,
    done: int,
    chunk: int,
    outputs: _Outputs,
    stop_after_chunks: int | None,
    clock: _Clock,
) -> Result:
    """Step every memory batch through chunks of updates; log and checkpoint in between."""
    from tqdm.auto import tqdm

    P, S = len(exp.configs), len(exp.seeds)
    B, U, batch_size = P * S, exp.configs[0].num_updates, exp.configs[0].batch_size
    labels, out_dir, ckpt_dir = exp.labels, outputs.out_dir, outputs.ckpt_dir
    csv_path = os.path.join(out_dir, "metrics.csv") if out_dir else None
    if csv_path:
        logs.truncate_rows(csv_path, done)
    tb = None
    if out_dir and outputs.tensorboard:
        logs.truncate_events(os.path.join(out_dir, "tb"), done * batch_size)  # events past the checkpoint
        tb = logs.TensorBoard(os.path.join(out_dir, "tb"), labels)
    history: dict[str, list] = {}
    bar = tqdm(
        total=U, initial=done, disable=not outputs.progress, desc=exp.name or exp.env, unit="upd", dynamic_ncols=True
    )
    t_start = time.time()
    chunks_run = 0
    spent = done < U and clock.offset > 0 and clock.out_of_time()  # resumed under a budget already spent
    if spent:
        print(f"[ppo_mjx] no time left ({clock.now():.0f} s >= max_seconds={clock.max_seconds:g}); nothing trained")
    last_save, diverged = clock.now(), np.zeros((P, S), bool)
    with _StopRequest(ckpt_dir is not None) as stop:
        while done < U and not spent:
            done = _chunk(exp, chunk_b, batch_cfgs, states, done, chunk, clock, csv_path, tb, history, bar, diverged)
            chunks_run += 1
            timed_out = clock.out_of_time() and done < U
            every, minutes = outputs.checkpoint_every, outputs.checkpoint_minutes
            if ckpt_dir and (
                (every and done % every == 0)
                or done >= U
                or timed_out
                or stop.signal
                or (minutes is not None and clock.now() - last_save >= minutes * 60)
            ):
                checkpoint.save(
                    ckpt_dir,
                    done,
                    {"state": states, "policy": policy_tree(states, B)},
                    dict(outputs.meta, split=split, update=done),
                    keep=outputs.keep,
                )
                last_save = clock.now()
                if tb:
                    tb.flush()
            if stop.signal or (stop_after_chunks and chunks_run >= stop_after_chunks and done < U):
                break
            if timed_out:
                print(
                    f"[ppo_mjx] stopped after {clock.now():.0f} s (max_seconds={clock.max_seconds:g}) at update "
                    f"{done}/{U}; resume to continue"
                )
                break
    bar.close()
    if tb:
        tb.close()
    if stop.signal:
        raise Interrupted(out_dir, done, U, stop.signal)
    if csv_path and os.path.exists(csv_path):
        logs.plot_curves(
            logs.read_rows(csv_path),
            os.path.join(out_dir, "learning_curve.png"),
            labels,
            S,
            outputs.curve_metrics,
            title=exp.name or exp.env,
        )
    metrics = {k: np.concatenate(v, -1) for k, v in history.items()}
    return Result(exp, metrics, _gather(states), split, time.time() - t_start)


def _chunk(exp, chunk_b, batch_cfgs, states, done, chunk, clock, csv_path, tb, history, bar, diverged) -> int:
    """One chunk of updates for every memory batch (states updated in place) and its logs
    (CSV, TensorBoard, progress, divergence warnings). Returns the updates done after it."""
    P, S = len(exp.configs), len(exp.seeds)
    B, U, batch_size = P * S, exp.configs[0].num_updates, exp.configs[0].batch_size
    n = min(chunk, U - done)
    t0 = time.time()
    out = []
    for k in range(len(states)):
        states[k], m = chunk_b(batch_cfgs[k], states[k], chunk, np.int32(n))
        out.append(m)
    metrics = [{key: v[:, :n] for key, v in m.items()} for m in _gather(out)]  # skipped updates dropped
    wall = time.time() - t0
    wall_end = clock.now()
    # [padded B, n] -> [P, S, n]
    flat = {key: np.concatenate([m[key] for m in metrics], 0) for key in metrics[0]}
    grid = {key: v[:B].reshape(P, S, n) for key, v in flat.items()}
    steps_per_s = n * batch_size * B / wall
    grid["steps_per_s"] = np.full((P, S, n), steps_per_s)
    # seconds since the run started, compile included; spread linearly over the chunk's updates
    grid["wall_s"] = np.broadcast_to(wall_end - wall * (n - 1 - np.arange(n)) / n, (P, S, n))
    for key, v in grid.items():
        history.setdefault(key, []).append(v)
    if csv_path:
        logs.write_rows(csv_path, _rows(grid, exp, done, n))
    if tb:
        for p in range(P):
            for i in range(n):
                tb.write(
                    p, int(grid["env_steps"][p, 0, i]), {k: float(logs.nanmean(v[p, :, i])) for k, v in grid.items()}
                )
    _warn_divergence(grid, exp, done, diverged)
    done += n
    bar.update(n)
    bar.set_postfix(ret=f"{logs.nanmean(grid['episode_return'][..., -1]):.3g}", sps=f"{steps_per_s:.3g}")
    return done


def _warn_divergence(grid: dict[str, np.ndarray], exp: Experiment, done: int, diverged: np.ndarray) -> None:
    """Say at once which runs' losses went non-finite in this chunk (grid leaves [P, S, n]),
    once per run; `diverged` [P, S] records them."""
    bad = ~(np.isfinite(grid["value_loss"]) & np.isfinite(grid["policy_loss"]))
    for p, s_, i in zip(*np.nonzero(bad)):
        if not diverged[p, s_]:
            diverged[p, s_] = True
            label = f"point {p} ({exp.labels[p]}) " if exp.grid else ""
            print(f"[ppo_mjx] warning: {label}seed {exp.seeds[s_]} diverged: non-finite loss at update {done + i + 1}")


def logged_metrics(run_dir: str, exp: Experiment) -> dict[str, np.ndarray]:
    """Every logged metric of a run directory, {name: [P, S, U]} from its metrics.csv: the whole
    history of a resumed run, whose `Result.metrics` hold only the part it trained."""
    rows = logs.read_rows(os.path.join(run_dir, "metrics.csv"))
    keys = [k for k in rows[0] if k not in logs.INDEX_COLUMNS and k not in exp.grid]
    # float32, as the program logged them, so statistics of a loaded run equal those of the trained one
    return {k: logs.curves(rows, k, len(exp.configs), len(exp.seeds))[1].astype(np.float32) for k in keys}


def resume_or_run(exp: Experiment, run_dir: str, resume: bool, **options) -> Result:
    """`run(exp, run_dir)`; with `resume` and a run already in `run_dir`, continue it instead (or
    only load it, when it had finished), the Result then carrying its whole logged history and
    wall-clock. For drivers that train several runs one after another (co-optimization)."""
    if not (resume and os.path.exists(RunDir(run_dir).config_path)):
        return run(exp, run_dir, **options)
    part = run(exp, run_dir, resume=True, **options)
    metrics = logged_metrics(run_dir, exp)
    return dataclasses.replace(part, metrics=metrics, wall_s=float(np.nanmax(metrics["wall_s"])))


def policy_tree(states, num_runs: int) -> dict:
    """{"params", "obs_stats"} of every run, leading axis = flat run index (point * seeds + seed)."""
    host = _gather([{"params": s.params, "obs_stats": s.obs_stats} for s in states])
    return jax.tree.map(lambda *xs: np.concatenate(xs, 0)[:num_runs], *host)


def _rows(grid: dict[str, np.ndarray], exp: Experiment, start: int, n: int) -> list[dict]:
    P, S = len(exp.configs), len(exp.seeds)
    rows = []
    for p in range(P):
        for s in range(S):
            for i in range(n):
                row = {"point": p, "seed": s, "update": start + i + 1}
                row.update({f: exp.grid[f][p] for f in exp.grid})
                row.update({k: float(v[p, s, i]) for k, v in grid.items()})
                rows.append(row)
    return rows

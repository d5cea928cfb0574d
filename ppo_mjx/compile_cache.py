"""JAX's persistent compilation cache, on by default for every entry point.

A rerun of the same command (train, sweep, evaluate, studies, acceptance, a notebook) then
loads its compiled programs from disk instead of compiling them again. JAX keys each entry
by the program, the compile options and the jax/jaxlib versions and backend, so a cache
shared across versions or GPUs is safe.

A training run also stores its traced and lowered programs (`Executable`, below, through
jax.export), so that a rerun skips tracing and lowering as well: the rest of a warm start.

Where: `--compile-cache DIR` on the command line, else $PPO_MJX_COMPILE_CACHE, else
$XDG_CACHE_HOME/ppo_mjx/jax (default ~/.cache/ppo_mjx/jax). "off" turns it off.
"""

from __future__ import annotations

import functools
import os
import re

ENV_VAR = "PPO_MJX_COMPILE_CACHE"
OFF = ("off", "none", "false", "0")


def default_dir() -> str:
    """The per-user cache directory: $XDG_CACHE_HOME/ppo_mjx/jax, or ~/.cache/ppo_mjx/jax."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(root, "ppo_mjx", "jax")


def resolve(flag: str | None = None) -> str | None:
    """The cache directory from the flag, the environment variable or the default; None when off."""
    where = flag if flag is not None else os.environ.get(ENV_VAR, default_dir())
    return None if where.strip().lower() in OFF else os.path.abspath(os.path.expanduser(where))


def enable(flag: str | None = None) -> str | None:
    """Point JAX's persistent compilation cache at `resolve(flag)` (every program that took
    over a second to compile is stored) and return the directory; None leaves it off. A
    cache directory that was already set (e.g. by tests) is kept unless `flag` names one."""
    import jax

    path = resolve(flag)
    if path is None:
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    if flag is None and jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    return path


# ------------------------------------------------------------------ stored programs
# JAX's cache above skips XLA's compile, but a rerun still traces and lowers the program
# (for an MJX env, most of a warm start). `Executable` stores the traced program (jax.export),
# keyed by everything that shapes it, so a warm rerun skips tracing and lowering too. A miss
# or an unreadable file traces again (and rewrites the file). It lives beside JAX's cache, in
# <cache>/executables/, and is off with it or with $PPO_MJX_EXECUTABLE_CACHE=off.
EXECUTABLES_VAR = "PPO_MJX_EXECUTABLE_CACHE"
KEEP_EXECUTABLES = 32  # the most recently used files kept; older ones are deleted


def executables_dir() -> str | None:
    """<JAX's cache dir>/executables, or None when either cache is off."""
    import jax

    if os.environ.get(EXECUTABLES_VAR, "").strip().lower() in OFF:
        return None
    if not (jax.config.jax_enable_compilation_cache and jax.config.jax_compilation_cache_dir):
        return None
    return os.path.join(jax.config.jax_compilation_cache_dir, "executables")


def program_key(name: str, parts: dict, args: tuple) -> str:
    """SHA-256 of what shapes a compiled program: its `name` and `parts` (e.g. the static
    config and static env options), the arguments' tree, shapes, dtypes and shardings (and
    static values), the code (provenance.code_fingerprint), library versions, devices and
    the XLA / JAX flags."""
    import hashlib
    import json

    import jax
    import jaxlib
    import mujoco

    def placement(x) -> str:
        """Which device holds which slice (equal for equivalent shardings, e.g. P() and
        P("batch") on a one-device mesh, which XLA's outputs swap between)."""
        sharding = getattr(x, "sharding", None)
        if sharding is None:
            return ""
        index = sharding.devices_indices_map(tuple(x.shape))
        return str(sorted((d.id, str(i)) for d, i in index.items()))

    def leaf(x):
        if hasattr(x, "shape") and hasattr(x, "dtype"):
            return [list(x.shape), str(x.dtype), bool(getattr(x, "weak_type", False)), placement(x)]
        return repr(x)

    leaves, tree = jax.tree.flatten(args)
    # MJX's static fields print as objects with addresses: drop them (the model is in `parts`)
    tree = re.sub(r" at 0x[0-9a-f]+", "", str(tree))
    described = {
        "name": name,
        "parts": parts,
        "tree": tree,
        "leaves": [leaf(x) for x in leaves],
        "code": _code(),
        "versions": [jax.__version__, jaxlib.__version__, mujoco.__version__],
        "devices": [f"{d.platform}:{d.device_kind}:{d.id}" for d in jax.devices()],
        "flags": [
            os.environ.get("XLA_FLAGS", ""),
            str(jax.config.jax_enable_x64),
            str(jax.config.jax_default_matmul_precision),
        ],
    }
    return hashlib.sha256(json.dumps(described, sort_keys=True, default=repr).encode()).hexdigest()


class Executable:
    """`fn` jitted once per argument signature. Where the executable cache is on, the traced
    and lowered program is exported (`jax.export`, StableHLO) and stored under its
    `program_key`, so that a rerun deserialises it instead of tracing and lowering again; XLA's
    compile of it is then JAX's persistent cache's hit.

        init = Executable(f, "init", {"config": ...})
        out = init(*args)               # load or trace, compile, then run
        shapes = init.out_shapes(*args)  # output ShapeDtypeStructs

    `static_argnums` are part of the key and are not passed to the compiled program;
    `donate_argnums` as in jax.jit. `parts` None (or the cache off): plain jax.jit, nothing
    stored. A stored program that cannot be read, or a program that cannot be exported (a
    custom call without a stability guarantee), falls back to plain jax.jit with a one-line
    note. The program is exported (not the compiled executable serialised) because XLA:CPU
    cannot serialise an executable that JAX's cache loaded, and one compiled again in the
    same process to work around that misses kernels when loaded."""

    def __init__(
        self,
        fn,
        name: str,
        parts: dict | None,
        static_argnums: tuple[int, ...] = (),
        donate_argnums: tuple[int, ...] = (),
    ):
        import jax

        self.fn, self.name, self.parts = fn, name, parts
        self.static_argnums, self.donate_argnums = tuple(static_argnums), tuple(donate_argnums)
        self.jitted = jax.jit(fn, static_argnums=self.static_argnums, donate_argnums=self.donate_argnums)
        self._programs: dict[str, _Program] = {}
        self._exports: dict[str, tuple | None] = {}
        self.loaded = 0  # programs this object loaded from disk (the rest were traced)

    def _path(self, args) -> tuple[str, str | None]:
        key = program_key(self.name, self.parts, args)
        where = executables_dir() if self.parts is not None else None
        return key, (os.path.join(where, f"{self.name}-{key[:32]}.bin") if where else None)

    def program(self, *args) -> _Program:
        """The compiled program for `args`: loaded and compiled, or traced, stored and compiled."""
        import jax

        key, path = self._path(args)
        if key not in self._programs:
            exported = self._exported(args, key, path)
            if exported is None:
                self._programs[key] = _Program(self._compile(args), None, self._dynamic)
            else:
                exported, out_tree = exported
                donated = set(self.donate_argnums)
                donate = tuple(
                    i for i, argnum in enumerate(_leaf_argnums(args, self.static_argnums)) if argnum in donated
                )
                _initialize_custom_calls()
                leaves = jax.tree.leaves(self._dynamic(args))
                compiled = jax.jit(exported.call, donate_argnums=donate).lower(*leaves).compile()
                self._programs[key] = _Program(compiled, out_tree, self._dynamic)
        return self._programs[key]

    def _exported(self, args, key: str, path: str | None):
        """(exported program, output tree) for `args` (whose `_path` is key, path), loaded or
        traced and stored; None where nothing is stored (the cache off, `parts` None, or a
        program that cannot be exported)."""
        import jax

        if key in self._exports:
            return self._exports[key]
        exported = None
        if path and os.path.exists(path):
            try:
                exported = self._load(path)
                self.loaded += 1
            except Exception as e:  # noqa: BLE001 - any unreadable or incompatible file: trace instead
                print(f"[ppo_mjx] stored program {os.path.basename(path)} not usable ({type(e).__name__}); tracing")
        if exported is None and path:
            leaves, in_tree = jax.tree.flatten(self._dynamic(args))
            try:
                exported = self._export(args, leaves, in_tree)
            except Exception as e:  # noqa: BLE001 - e.g. an unstable custom call: plain jit, not stored
                print(f"[ppo_mjx] program {self.name} not exportable ({type(e).__name__}); not stored")
            else:
                try:
                    self._store(path, *exported)
                except Exception as e:  # noqa: BLE001 - a cache that cannot be written only costs speed
                    print(f"[ppo_mjx] could not store the program ({type(e).__name__}: {e})")
        self._exports[key] = exported
        return exported

    def _compile(self, args):
        return self.jitted.lower(*args).compile()

    def _export(self, args, leaves, in_tree):
        """The program as a function of the flat dynamic leaves, exported; and its output tree."""
        import jax

        statics = {i: args[i] for i in self.static_argnums}
        out_trees = []

        def flat(*flat_leaves):
            dynamic = iter(jax.tree.unflatten(in_tree, flat_leaves))
            full = [statics[i] if i in statics else next(dynamic) for i in range(len(args))]
            out_leaves, out_tree = jax.tree.flatten(self.fn(*full))
            out_trees.append(out_tree)
            return out_leaves

        avals = [jax.typeof(x) for x in leaves]  # shape, dtype and weak type as jax.jit sees them
        specs = [
            jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=getattr(x, "sharding", None), weak_type=a.weak_type)
            for a, x in zip(avals, leaves)
        ]
        exported = jax.export.export(jax.jit(flat))(*specs)
        # what a rerun loads: the same program, hence the same outputs (no weak types) and XLA cache key
        return jax.export.deserialize(exported.serialize()), out_trees[-1]

    def _load(self, path: str):
        import pickle

        import jax

        with open(path, "rb") as f:
            payload, out_tree = pickle.load(f)
        exported = jax.export.deserialize(payload)
        os.utime(path)  # recently used
        jax.monitoring.record_event("/ppo_mjx/executable_loaded")  # counted by the bench's compile probe
        return exported, out_tree

    def _store(self, path: str, exported, out_tree) -> None:
        import pickle

        os.makedirs(os.path.dirname(path), exist_ok=True)
        payload = bytes(exported.serialize())
        tmp = f"{path}.{os.getpid()}.tmp"
        try:
            with open(tmp, "wb") as f:
                pickle.dump((payload, out_tree), f)
            os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        stored = sorted((os.path.getmtime(p), p) for p in _bin_files(os.path.dirname(path)))
        for _, old in stored[:-KEEP_EXECUTABLES]:
            try:
                os.remove(old)
            except FileNotFoundError:  # another process pruned it first
                pass

    def _dynamic(self, args) -> tuple:
        return tuple(a for i, a in enumerate(args) if i not in self.static_argnums)

    def __call__(self, *args):
        return self.program(*args)(*args)

    def out_shapes(self, *args):
        """The outputs' ShapeDtypeStructs for `args`, without compiling (a state too large for
        memory is refused on these before XLA tries to allocate it)."""
        import jax

        exported = self._exported(args, *self._path(args))
        if exported is None:
            return jax.eval_shape(self.jitted, *args)
        exported, out_tree = exported
        return jax.tree.unflatten(out_tree, [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals])


class _Program:
    """A compiled program and how to call it: with the Executable's own arguments (static ones
    dropped), flattened when `out_tree` is set (an exported program takes and returns leaves)."""

    def __init__(self, compiled, out_tree, dynamic):
        self.compiled, self.out_tree, self._dynamic = compiled, out_tree, dynamic

    def __call__(self, *args):
        import jax

        if self.out_tree is None:
            return self.compiled(*self._dynamic(args))
        return jax.tree.unflatten(self.out_tree, self.compiled(*jax.tree.leaves(self._dynamic(args))))


def _leaf_argnums(args, static_argnums) -> list[int]:
    """For each leaf of the dynamic arguments, the argument number it came from."""
    import jax

    return [i for i, a in enumerate(args) if i not in static_argnums for _ in jax.tree.leaves(a)]


def task_id(env) -> str | None:
    """What of a task (envs.MjxTask) shapes its programs beyond its options: the source of its
    class and base classes and its compiled MuJoCo model (MJB bytes). None where the source is
    not on disk (a class typed into a notebook): such a task's programs are not stored."""
    import hashlib
    import inspect

    import mujoco
    import numpy as np

    digest = hashlib.sha256()
    try:
        for cls in type(env).__mro__[:-1]:  # all but object
            digest.update(inspect.getsource(cls).encode())
    except (OSError, TypeError):
        return None
    model = np.zeros(mujoco.mj_sizeModel(env.mj_model), np.uint8)
    mujoco.mj_saveModel(env.mj_model, None, model)
    digest.update(model.tobytes())
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def _code() -> dict[str, str]:
    """The code this process runs (its modules are imported once), by its files' bytes: an
    edit of form only costs a rerun one trace, and hashing syntax trees would cost every warm
    start a tenth of a second."""
    from ppo_mjx import provenance

    return provenance.code_fingerprint(by_bytes=True)


def _bin_files(directory: str) -> list[str]:
    return [os.path.join(directory, f) for f in os.listdir(directory) if f.endswith(".bin")]


def _initialize_custom_calls() -> None:
    """LAPACK's CPU kernels (e.g. the orthogonal initialiser's QR) are bound lazily when a
    program using them is lowered; a loaded program skips lowering, so bind them first."""
    try:
        from jax._src.lax import linalg

        linalg.initialize_lapack()
    except (ImportError, AttributeError):
        pass

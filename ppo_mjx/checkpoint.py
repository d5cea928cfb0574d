"""Orbax checkpoints of the full training state (grids included) with compatibility checks.

A checkpoint holds every leaf of the run's list of batch TrainStates (params, Adam
state, current lr, normaliser statistics, env states, PRNG keys, update counter) and a
JSON `meta` (config of every grid point, env and its options, observation/action sizes,
leaf shapes). Orbax writes each step into a temporary directory and renames it when
complete, so a save killed midway leaves the previous step intact and loadable.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

# Meta fields that must match between a checkpoint and the run restoring it.
COMPATIBLE_FIELDS = ("env", "obs_size", "action_size", "num_points", "static_config")


class CheckpointError(ValueError):
    """Missing, corrupt or incompatible checkpoint."""


class IncompatibleCheckpoint(CheckpointError):
    """A readable checkpoint of another run (an older step would not fit either)."""


def _manager(directory: str, keep: int | None = None, create: bool = False) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(directory), options=options)


def _leaves_dict(tree) -> dict[str, np.ndarray]:
    """Leaves by position; zero-size leaves (empty contact buffers) are rebuilt from the target."""
    leaves = jax.tree.leaves(jax.device_get(tree))
    return {f"{i:05d}": np.asarray(x) for i, x in enumerate(leaves) if np.size(x)}


def save(directory: str, step: int, items: dict[str, Any], meta: dict, keep: int = 3) -> None:
    """Write named pytrees of arrays (`items`) and `meta` as checkpoint `step`; keep the last `keep` (0: all)."""
    meta = dict(meta, leaf_shapes={name: [list(np.shape(x)) for x in jax.tree.leaves(t)] for name, t in items.items()})
    args = {name: ocp.args.StandardSave(_leaves_dict(t)) for name, t in items.items()}
    with _manager(directory, keep=keep or None, create=True) as mngr:
        mngr.save(step, args=ocp.args.Composite(meta=ocp.args.JsonSave(meta), **args))
        mngr.wait_until_finished()


def all_steps(directory: str) -> list[int]:
    """Steps of the complete checkpoints in `directory` (as Orbax sees them), ascending."""
    if not os.path.isdir(directory):
        return []
    with _manager(directory) as mngr:
        return sorted(mngr.all_steps())


def latest_step(directory: str) -> int:
    if not os.path.isdir(directory):
        raise CheckpointError(f"no checkpoint directory at {directory!r}")
    steps = all_steps(directory)
    if not steps:
        raise CheckpointError(f"no complete checkpoint in {directory!r}")
    return steps[-1]


def load_meta(directory: str, step: int | None = None) -> tuple[int, dict]:
    """(step, meta) of checkpoint `step`, or of the newest checkpoint whose meta reads."""
    return _newest_readable(directory, step, lambda s: _read(directory, s, "meta", ocp.args.JsonRestore()))


def _read(directory: str, step: int, item: str, args):
    """One item of checkpoint `step`; an unreadable one is a one-line CheckpointError."""
    try:
        with _manager(directory) as mngr:
            return mngr.restore(step, args=ocp.args.Composite(**{item: args}))[item]
    except Exception as e:  # orbax raises many types (and long async tracebacks) for unreadable files
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
        raise CheckpointError(
            f"checkpoint step {step} in {directory!r} is corrupt or truncated ({item}: {first})"
        ) from None


def _newest_readable(directory: str, step: int | None, read):
    """(step, read(step)) for `step`; with step None, for the newest step that reads, saying
    which corrupt ones it passed over (a save killed midway never leaves one, but a disk can)."""
    if step is not None:
        return step, read(step)
    steps = all_steps(directory) if os.path.isdir(directory) else []
    if not steps:
        latest_step(directory)  # raises the missing-checkpoint error
    errors = []
    for s in reversed(steps):
        try:
            value = read(s)
        except IncompatibleCheckpoint:
            raise
        except CheckpointError as e:
            errors.append(str(e))
            continue
        if errors:
            print(f"[ppo_mjx] warning: {'; '.join(errors)}; using step {s}, the newest intact checkpoint")
        return s, value
    raise CheckpointError(f"no readable checkpoint in {directory!r}: " + "; ".join(errors))


def check_compatible(meta: dict, expected: dict, directory: str) -> None:
    """Raise CheckpointError naming each field where the checkpoint differs from this run."""
    diffs = [
        f"{k}: checkpoint has {meta.get(k)!r}, this run has {expected[k]!r}"
        for k in COMPATIBLE_FIELDS
        if k in expected and meta.get(k) != expected[k]
    ]
    if diffs:
        raise IncompatibleCheckpoint(f"checkpoint in {directory!r} is incompatible with this run: " + "; ".join(diffs))


def restore(directory: str, item: str, target: Any, expected_meta: dict | None = None, step: int | None = None):
    """Restore the pytree saved as `item` into the structure of `target` (arrays or ShapeDtypeStructs).

    Returns (step, tree, meta). Raises CheckpointError if the checkpoint is missing,
    unreadable, or incompatible with `expected_meta` or with `target`'s leaf shapes.
    """
    step, (meta, restored) = _newest_readable(
        directory, step, lambda s: _read_item(directory, s, item, target, expected_meta)
    )
    leaves, treedef = jax.tree.flatten(target)
    values = [
        np.asarray(restored[f"{i:05d}"]) if f"{i:05d}" in restored else np.zeros(np.shape(x), x.dtype)
        for i, x in enumerate(leaves)
    ]
    tree = jax.tree.unflatten(treedef, values)
    return step, tree, meta


def _read_item(directory: str, step: int, item: str, target: Any, expected_meta: dict | None) -> tuple[dict, dict]:
    """(meta, leaves by position) of `item` at checkpoint `step`, checked against `expected_meta`
    (the run's sizes, by name) and then against `target`'s shapes."""
    meta = _read(directory, step, "meta", ocp.args.JsonRestore())
    if expected_meta:
        check_compatible(meta, expected_meta, directory)
    leaves = jax.tree.leaves(target)
    shapes = [list(np.shape(x)) for x in leaves]
    saved = meta.get("leaf_shapes", {}).get(item)
    if saved is None:
        raise CheckpointError(f"checkpoint in {directory!r} has no item {item!r}")
    if saved != shapes:
        mism = [f"leaf {i}: checkpoint {a} vs run {b}" for i, (a, b) in enumerate(zip(saved, shapes)) if a != b][:5]
        raise IncompatibleCheckpoint(
            f"checkpoint {item!r} in {directory!r} does not match this run's shapes "
            f"({len(saved)} vs {len(shapes)} arrays; {mism})"
        )
    abstract = {
        f"{i:05d}": jax.ShapeDtypeStruct(np.shape(x), x.dtype) for i, x in enumerate(leaves) if np.prod(np.shape(x))
    }
    return meta, _read(directory, step, item, ocp.args.StandardRestore(abstract))

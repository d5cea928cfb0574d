"""What the studies of experiments/ share: one tiny sizing, JSON with one convention for
non-finite numbers, one number format, and the writer of a generated block of a markdown
file (results.md's, the README's). A study imports these from here, never from another study."""

from __future__ import annotations

import json
import os

import numpy as np


def tiny_config(updates: int) -> dict:
    """The tiny learner of every CPU-sized run (PPO_MJX_TINY=1, --tiny): the static sizes that
    the tests and notebooks share (ppo_mjx.notebook.TINY_CONFIG, so that their programs are one
    another's compile-cache hits), trained for `updates` updates."""
    from ppo_mjx import notebook

    sizes = notebook.TINY_CONFIG
    return dict(sizes, total_steps=sizes["num_envs"] * sizes["rollout_length"] * updates)


def is_tiny(tiny: bool | None = None) -> bool:
    """`tiny` if given, else the one shared setting PPO_MJX_TINY=1 (ppo_mjx.notebook.tiny)."""
    from ppo_mjx import notebook

    return bool(tiny) if tiny is not None else notebook.tiny()


def jsonable(x):
    """`x` with numpy scalars and arrays as Python numbers and lists, dict keys as strings, and
    every non-finite float (NaN, ±inf) as None: the studies' JSON is strict JSON, null for a
    number that does not exist."""
    if isinstance(x, dict):
        return {(k if isinstance(k, str) else str(k)): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: str, data, indent: int = 2) -> None:
    """`data` as strict JSON (`jsonable`) at `path`."""
    with open(path, "w") as f:
        json.dump(jsonable(data), f, indent=indent, allow_nan=False)


def fmt(c: dict, digits: int = 3) -> str:
    """'mean ± ci' of a {"mean", "ci"} summary ('mean' when the CI is undefined, e.g. one seed;
    '–' when there is no mean)."""
    if c["mean"] is None or not np.isfinite(c["mean"]):
        return "–"
    if c.get("ci") is None or not np.isfinite(c["ci"]):
        return f"{c['mean']:.{digits}g}"
    return f"{c['mean']:.{digits}g} ± {c['ci']:.2g}"


def wall_per_update(result) -> np.ndarray:
    """Cumulative wall-clock seconds [U] at the end of each update of a runner.Result (all of
    its runs share one program; the first chunk includes compilation)."""
    sps = result.metrics["steps_per_s"][0, 0]
    batch = result.experiment.configs[0].batch_size * result.split["runs"]
    return np.cumsum(batch / sps)


def replace_block(text: str, begin: str, end: str, block: str) -> str:
    """`text` with `block` (which starts with `begin` and ends with `end`) in place of the one
    between those markers, or appended after a blank line; the rest of `text` as it was."""
    if begin in text:
        return text[: text.index(begin)] + block + text[text.index(end) + len(end) :]
    return text.rstrip("\n") + "\n\n" + block + "\n"


def write_block(path: str, begin: str, end: str, block: str, title: str = "# Results\n") -> None:
    """`replace_block` in the file at `path` (a new file starts with `title`)."""
    text = open(path).read() if os.path.exists(path) else title
    with open(path, "w") as f:
        f.write(replace_block(text, begin, end, block))

"""Helpers for the notebooks in `notebooks/`: the tiny/full setting, output directories,
showing the figures the library writes, and stripping outputs before a commit. Importing
it turns on JAX's persistent compilation cache (`ppo_mjx.compile_cache`), as every command does.

Every notebook reads ONE setting, the environment variable PPO_MJX_TINY=1, which shrinks
envs, networks and steps so that it runs in about a minute on a CPU (CI runs them so);
without it they use the GPU-sized presets.

    from ppo_mjx import notebook as nb
    cfg = nb.config("reach_skrl", tiny_updates=4)   # the preset, or its tiny version
    run_dir = nb.out_dir("quickstart")               # fresh dir under $PPO_MJX_OUT (default runs/notebooks)

Outputs are kept out of git:

    python -m ppo_mjx.notebook strip notebooks/*.ipynb   # remove outputs and execution counts
    python -m ppo_mjx.notebook check notebooks/*.ipynb   # exit 1 if any notebook has them
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Sequence, TypeVar

from ppo_mjx import compile_cache, process
from ppo_mjx.process import TINY_ENV, tiny  # noqa: F401 - the notebooks' setting, read here as nb.tiny()

process.configure()  # a notebook's first import: headless GL and the CPU's XLA flags, before mujoco and jax load
compile_cache.enable()  # a notebook reruns the same programs: load them from the persistent cache

T = TypeVar("T")

OUT_ENV = "PPO_MJX_OUT"
DEFAULT_OUT = os.path.join("runs", "notebooks")

# The tiny learner: the static sizes of the test suite's shared config (tests/common.py).
TINY_CONFIG: dict[str, Any] = dict(
    num_envs=8, rollout_length=16, num_epochs=2, num_minibatches=2, policy_hidden=(16,), value_hidden=(16,)
)


def pick(tiny_value: T, full_value: T) -> T:
    """`tiny_value` under PPO_MJX_TINY=1, else `full_value`."""
    return tiny_value if tiny() else full_value


def shrink(cfg, tiny_updates: int = 4):
    """`cfg` itself, or under PPO_MJX_TINY=1 `cfg` with its sizes replaced by TINY_CONFIG
    and `tiny_updates` updates (the hyperparameters, e.g. gamma or the schedule, are kept)."""
    if tiny():
        n = TINY_CONFIG["num_envs"] * TINY_CONFIG["rollout_length"] * tiny_updates
        cfg = cfg.with_overrides(dict(TINY_CONFIG, total_steps=n))
    return cfg.validate()


def config(preset: str, tiny_updates: int = 4, **overrides: Any):
    """The PPOConfig of the named preset with `overrides`, shrunk by `shrink` when tiny."""
    from ppo_mjx import presets

    return shrink(presets.get(preset).build_config(**overrides), tiny_updates)


def out_root() -> str:
    """$PPO_MJX_OUT, or runs/notebooks."""
    return os.environ.get(OUT_ENV) or DEFAULT_OUT


def out_dir(name: str) -> str:
    """A path under out_root() for a new run: `name`, or `name-2`, `name-3`, ... when taken
    (runner.run refuses to overwrite a run, so re-running a notebook needs a fresh one).
    The directory itself is not created."""
    root = out_root()
    os.makedirs(root, exist_ok=True)
    path, i = os.path.join(root, name), 1
    while os.path.exists(path):
        i += 1
        path = os.path.join(root, f"{name}-{i}")
    return path


def show_image(path: str, width: int | None = None):
    """Display an image file the library wrote (learning_curve.png, generalization.png...)."""
    from IPython.display import Image, display

    display(Image(filename=path, width=width))


def show_video(path: str, width: int | None = None) -> None:
    """Display an MP4 the library wrote (e.g. `evaluate(..., video=path)`) inline, embedded
    in the notebook. (mediapy.read_video cannot read it back with imageio-ffmpeg's ffmpeg 9.)"""
    from IPython.display import Video, display

    display(Video(path, embed=True, width=width, html_attributes="controls loop autoplay muted"))


def show_markdown(text: str) -> None:
    """Display markdown (e.g. `evaluate.format_table(report)`, a sweep's summary.md)."""
    from IPython.display import Markdown, display

    display(Markdown(text))


# -------------------------------------------------------------- clean notebooks
def problems(nb: dict) -> list[str]:
    """Cells of a notebook (nbformat JSON dict) that have outputs or execution counts."""
    out = []
    for i, cell in enumerate(nb.get("cells", [])):
        if cell.get("cell_type") != "code":
            continue
        if cell.get("outputs"):
            out.append(f"cell {i}: has outputs")
        if cell.get("execution_count") is not None:
            out.append(f"cell {i}: has execution_count {cell['execution_count']}")
    return out


def strip(nb: dict) -> dict:
    """The notebook with every code cell's outputs and execution count removed (in place)."""
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        meta = cell.get("metadata", {})
        for key in ("execution", "ExecuteTime", "collapsed", "scrolled"):
            meta.pop(key, None)
    nb.get("metadata", {}).pop("widgets", None)
    return nb


def strip_file(path: str) -> bool:
    """Strip one .ipynb file; returns True if it changed."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    nb = strip(json.loads(text))
    new = json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"  # as nbformat writes
    if new == text:
        return False
    with open(path, "w", encoding="utf-8") as f:
        f.write(new)
    return True


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ppo_mjx.notebook", description="Keep notebooks output-free.")
    parser.add_argument("command", choices=["strip", "check"])
    parser.add_argument("paths", nargs="+", metavar="NOTEBOOK.ipynb")
    args = parser.parse_args(argv)
    bad = 0
    for path in args.paths:
        if args.command == "strip":
            if strip_file(path):
                print(f"stripped {path}")
        else:
            with open(path, encoding="utf-8") as f:
                found = problems(json.load(f))
            for p in found:
                print(f"{path}: {p}")
            bad += bool(found)
    if bad:
        print(f"{bad} notebook(s) have outputs; run: python -m ppo_mjx.notebook strip {' '.join(args.paths)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

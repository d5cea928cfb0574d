"""The notebooks in notebooks/ run top to bottom in the tiny setting, and are committed clean.

Each notebook is executed by nbclient in a fresh kernel of this interpreter with
PPO_MJX_TINY=1, its outputs written to a temporary PPO_MJX_OUT (never into the repo), and the
test suite's JAX compile cache shared with the kernel. A cell that raises fails the test.
The kernels inherit the tests' XLA flags (conftest: optimisation level 0, as compilation
dominates these tiny runs).
"""

import glob
import json
import os
import sys
import time

import pytest

from ppo_mjx import notebook

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))
CACHE = os.path.join(ROOT, ".pytest_cache", "jax")
TIMEOUT_S = 600  # per cell


def test_there_are_notebooks():
    names = [os.path.basename(p) for p in NOTEBOOKS]
    for name in ("01_quickstart", "02_hyperparameter_sweeps", "03_co_optimization", "04_custom_env"):
        assert f"{name}.ipynb" in names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_is_committed_without_outputs(path):
    with open(path, encoding="utf-8") as f:
        found = notebook.problems(json.load(f))
    assert not found, f"{path}: {found}; run: python -m ppo_mjx.notebook strip notebooks/*.ipynb"


def test_strip_removes_outputs_and_counts(tmp_path):
    import nbformat
    from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

    nb = new_notebook(
        cells=[
            new_markdown_cell("# t"),
            new_code_cell(
                "1 + 1",
                execution_count=3,
                outputs=[new_output("execute_result", {"text/plain": "2"}, execution_count=3)],
            ),
        ]
    )
    path = tmp_path / "t.ipynb"
    nbformat.write(nb, str(path))
    assert notebook.main(["check", str(path)]) == 1
    assert notebook.strip_file(str(path)) is True
    assert notebook.main(["check", str(path)]) == 0
    assert notebook.strip_file(str(path)) is False  # idempotent
    cell = json.loads(path.read_text())["cells"][1]
    assert cell["outputs"] == [] and cell["execution_count"] is None and "".join(cell["source"]) == "1 + 1"


def test_tiny_setting_and_out_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("PPO_MJX_TINY", "1")
    monkeypatch.setenv("PPO_MJX_OUT", str(tmp_path))
    assert notebook.tiny() and notebook.pick("a", "b") == "a"
    cfg = notebook.config("reach_skrl", tiny_updates=3)
    assert cfg.num_envs == notebook.TINY_CONFIG["num_envs"] and cfg.num_updates == 3
    assert cfg.learning_rate == 1e-3 and cfg.lr_schedule == 2  # the preset's hyperparameters are kept
    first = notebook.out_dir("run")
    assert first == str(tmp_path / "run")
    os.makedirs(first)
    assert notebook.out_dir("run") == str(tmp_path / "run-2")
    monkeypatch.setenv("PPO_MJX_TINY", "0")
    assert not notebook.tiny() and notebook.config("reach_skrl").num_envs == 4096


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_runs_in_tiny_setting(path, tmp_path, monkeypatch):
    import nbclient
    import nbformat

    # The kernel inherits this environment (jupyter_client also resolves the kernelspec's
    # "python" to sys.executable, i.e. this venv's interpreter).
    monkeypatch.setenv("PPO_MJX_TINY", "1")
    monkeypatch.setenv("PPO_MJX_OUT", str(tmp_path / "runs"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH")) if p))
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    monkeypatch.setenv("JAX_PLATFORMS", os.environ.get("JAX_PLATFORMS", "cpu"))
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", os.environ.get("JAX_COMPILATION_CACHE_DIR", CACHE))
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
    with open(path, encoding="utf-8") as f:
        nb = nbformat.read(f, as_version=4)
    client = nbclient.NotebookClient(
        nb, kernel_name="python3", timeout=TIMEOUT_S, allow_errors=False, resources={"metadata": {"path": ROOT}}
    )
    t0 = time.time()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as e:  # the message holds the cell and traceback
        pytest.fail(f"{os.path.basename(path)} raised:\n{str(e)[-4000:]}")
    print(f"{os.path.basename(path)}: {time.time() - t0:.1f} s", file=sys.stderr)
    assert os.listdir(tmp_path / "runs")  # the runs went to the temporary PPO_MJX_OUT

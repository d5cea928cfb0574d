"""The persistent compilation cache: a second identical run in a fresh process loads its
programs from disk (JAX's cache-hit events, seen by the bench's compile probe), every command's
--compile-cache flag points JAX at it, and "off" turns it off. The executable cache stores
whole compiled programs: a rerun loads them (no tracing), trains bitwise the same, and a
changed program or an unreadable file falls back to compiling."""

import argparse
import os

import jax
import numpy as np
import pytest

import envs
from ppo_mjx import cli, compile_cache, runner

from tests.common import TINY


def test_a_rerun_in_a_fresh_process_loads_its_programs_from_the_cache():
    from experiments.bench.compile import measure_compile

    row = measure_compile(
        "pendulum", "pendulum_gpu", 16, quick=True, parts=False
    )  # cold, warm, store, warm_exe: one cache
    assert row["cold_compile_s"] > 0 and row["cold_first_update_s"] >= row["cold_compile_s"]
    assert row["warm_cache_hits"] >= 1 and row["warm_compile_s"] < row["cold_compile_s"]  # the training chunk loaded
    # the third process loads init and the chunk whole; the first stored them, the second had them off
    assert row["store_exe_loaded"] == 0 and row["warm_exe_loaded"] == 2
    assert (
        row["warm_exe_compile_s"] < row["cold_compile_s"]
        and row["warm_exe_from_start_s"] > row["warm_exe_first_update_s"]
    )


def test_the_flag_points_jax_at_the_directory_and_off_turns_it_off(tmp_path):
    before = jax.config.jax_enable_compilation_cache, jax.config.jax_compilation_cache_dir
    try:
        cli.parse_args(argparse.ArgumentParser(), ["--compile-cache", str(tmp_path / "c")])
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "c") and (tmp_path / "c").is_dir()
        jax.config.update("jax_compilation_cache_dir", before[1])
        assert compile_cache.enable() == before[1]  # no flag: a directory already set (the tests') stays
        assert compile_cache.enable("off") is None and jax.config.jax_enable_compilation_cache is False
    finally:
        jax.config.update("jax_enable_compilation_cache", before[0])
        jax.config.update("jax_compilation_cache_dir", before[1])


def test_the_cache_directory_comes_from_the_flag_the_environment_or_the_default(monkeypatch):
    monkeypatch.delenv(compile_cache.ENV_VAR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere")
    assert compile_cache.resolve() == "/somewhere/ppo_mjx/jax"
    monkeypatch.setenv(compile_cache.ENV_VAR, "/elsewhere")
    assert compile_cache.resolve() == "/elsewhere"
    assert compile_cache.resolve("/flag") == "/flag"
    monkeypatch.setenv(compile_cache.ENV_VAR, "off")
    assert compile_cache.resolve() is None and compile_cache.resolve("OFF") is None


@pytest.fixture
def executable_cache(tmp_path, monkeypatch):
    """A fresh JAX cache directory (hence executable cache) for one test."""
    before = jax.config.jax_compilation_cache_dir
    monkeypatch.delenv(compile_cache.EXECUTABLES_VAR, raising=False)
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "jax"))
    yield tmp_path / "jax" / "executables"
    jax.config.update("jax_compilation_cache_dir", before)


def _train(env_options=None):
    exp = runner.Experiment(env="pendulum", configs=[TINY], seeds=[0], env_options=env_options or {})
    return runner.run(exp, progress=False, tensorboard=False)


def test_a_rerun_loads_the_stored_executables_and_trains_bitwise_the_same(executable_cache, monkeypatch):
    first = _train()
    stored = sorted(os.listdir(executable_cache))
    assert [f.split("-")[0] for f in stored] == ["chunk", "init"]
    # a rerun must not trace either program: it loads both
    for traces in ("_compile", "_export"):
        monkeypatch.setattr(compile_cache.Executable, traces, lambda *a: pytest.fail("traced on a warm rerun"))
    loads = []
    monkeypatch.setattr(
        compile_cache.Executable,
        "_load",
        lambda self, path, real=compile_cache.Executable._load: loads.append(path) or real(self, path),
    )
    second = _train()
    assert len(loads) == 2
    for a, b in zip(jax.tree.leaves(first.states), jax.tree.leaves(second.states)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_a_changed_program_or_an_unreadable_file_is_traced_again(executable_cache, capsys):
    reference = _train()
    for f in os.listdir(executable_cache):  # corrupt every stored program
        (executable_cache / f).write_bytes(b"not an executable")
    again = _train()
    assert "not usable" in capsys.readouterr().out
    for a, b in zip(jax.tree.leaves(again.states), jax.tree.leaves(reference.states)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert all((executable_cache / f).read_bytes() != b"not an executable" for f in os.listdir(executable_cache))
    _train({"episode_seconds": 10.0})  # a static env option shapes the program: two new files
    assert len(os.listdir(executable_cache)) == 4


def test_the_key_follows_what_shapes_the_program():
    args = (np.zeros((2, 3), np.float32), 5)
    key = compile_cache.program_key("chunk", {"config": {"num_envs": 8}}, args)
    assert key == compile_cache.program_key("chunk", {"config": {"num_envs": 8}}, args)
    assert key != compile_cache.program_key("chunk", {"config": {"num_envs": 16}}, args)
    assert key != compile_cache.program_key("chunk", {"config": {"num_envs": 8}}, (np.zeros((2, 4), np.float32), 5))
    assert key != compile_cache.program_key("chunk", {"config": {"num_envs": 8}}, (args[0], 6))  # a static argument
    assert key != compile_cache.program_key("init", {"config": {"num_envs": 8}}, args)
    reach, lift = envs.make("franka_reach"), envs.make("franka_lift")
    assert compile_cache.task_id(reach) != compile_cache.task_id(lift)
    assert compile_cache.task_id(envs.make("pendulum", timestep=0.005)) != compile_cache.task_id(envs.make("pendulum"))

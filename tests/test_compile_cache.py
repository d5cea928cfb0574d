"""The persistent compilation cache: a second identical run in a fresh process loads its
programs from disk (JAX's cache-hit events, seen by the bench's compile probe), every command's
--compile-cache flag points JAX at it, and "off" turns it off."""
import argparse

import jax

from ppo_mjx import cli, compile_cache


def test_a_rerun_in_a_fresh_process_loads_its_programs_from_the_cache():
    from experiments.bench.compile import measure_compile

    row = measure_compile("pendulum", "pendulum_gpu", 16, quick=True, parts=False)  # cold, then warm: one cache
    assert row["cold_compile_s"] > 0 and row["cold_first_update_s"] >= row["cold_compile_s"]
    assert row["warm_cache_hits"] >= 1 and row["warm_compile_s"] < row["cold_compile_s"]  # the training chunk loaded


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

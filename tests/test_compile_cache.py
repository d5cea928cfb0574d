"""The persistent compilation cache: a second identical run in a fresh process loads its
programs from disk (JAX's cache-hit events), and "off" turns it off."""
import os
import subprocess
import sys
import textwrap

from ppo_mjx import compile_cache

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

RUN = textwrap.dedent("""
    import sys
    from jax import monitoring
    events = []
    monitoring.register_event_listener(lambda name, **kw: events.append(name))
    from ppo_mjx import cli
    cli.train_main(["--env", "pendulum", "--num-envs", "8", "--total-steps", "256", "--set", "rollout_length=16",
                    "--set", "num_minibatches=2", "--set", "num_epochs=1", "--set", "policy_hidden=8",
                    "--set", "value_hidden=8", "--no-progress", "--out", sys.argv[1], "--compile-cache", sys.argv[2]])
    print("HITS", events.count("/jax/compilation_cache/cache_hits"),
          "MISSES", events.count("/jax/compilation_cache/cache_misses"))
""")


def _train(out: str, cache: str, env: dict | None = None) -> tuple[int, int]:
    proc = subprocess.run([sys.executable, "-c", RUN, out, cache], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu", **(env or {})}, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [l for l in proc.stdout.splitlines() if l.startswith("HITS")][-1].split()
    return int(line[1]), int(line[3])


def test_a_rerun_in_a_fresh_process_loads_its_programs_from_the_cache(tmp_path):
    cache = str(tmp_path / "cache")
    hits, misses = _train(str(tmp_path / "a"), cache)
    assert hits == 0 and misses >= 2 and os.listdir(cache)  # init and the training chunk, written
    hits, misses = _train(str(tmp_path / "b"), cache)
    assert hits >= 2 and misses == 0


def test_off_turns_the_cache_off_and_the_default_keeps_a_directory_already_set():
    import jax

    before = jax.config.jax_enable_compilation_cache, jax.config.jax_compilation_cache_dir
    try:
        assert compile_cache.enable() == before[1]  # the tests' own cache directory stays
        assert compile_cache.enable("off") is None and jax.config.jax_enable_compilation_cache is False
    finally:
        jax.config.update("jax_enable_compilation_cache", before[0])


def test_the_cache_directory_comes_from_the_flag_the_environment_or_the_default(monkeypatch):
    monkeypatch.delenv(compile_cache.ENV_VAR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere")
    assert compile_cache.resolve() == "/somewhere/ppo_mjx/jax"
    monkeypatch.setenv(compile_cache.ENV_VAR, "/elsewhere")
    assert compile_cache.resolve() == "/elsewhere"
    assert compile_cache.resolve("/flag") == "/flag"
    monkeypatch.setenv(compile_cache.ENV_VAR, "off")
    assert compile_cache.resolve() is None and compile_cache.resolve("OFF") is None

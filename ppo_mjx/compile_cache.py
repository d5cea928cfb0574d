"""JAX's persistent compilation cache, on by default for every entry point.

A rerun of the same command (train, sweep, evaluate, studies, acceptance, a notebook) then
loads its compiled programs from disk instead of compiling them again. JAX keys each entry
by the program, the compile options and the jax/jaxlib versions and backend, so a cache
shared across versions or GPUs is safe.

Where: `--compile-cache DIR` on the command line, else $PPO_MJX_COMPILE_CACHE, else
$XDG_CACHE_HOME/ppo_mjx/jax (default ~/.cache/ppo_mjx/jax). "off" turns it off.
"""
from __future__ import annotations

import os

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

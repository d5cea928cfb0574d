import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
import envs  # noqa: E402,F401  (picks MUJOCO_GL, sets the CPU-only XLA flags before jax starts)
import jax  # noqa: E402

# Tests compile the same small programs many times (and in subprocesses): share them.
CACHE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".pytest_cache", "jax")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", CACHE)
jax.config.update("jax_compilation_cache_dir", CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

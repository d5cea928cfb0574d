import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
from ppo_mjx import process  # noqa: E402

process.configure()  # MUJOCO_GL and the CPU-only XLA flags, before mujoco and jax start
# Tests compile many small programs and run each briefly: XLA's cheapest CPU code generation
# (-O0, no expensive LLVM passes) cut a cold-cache run of test_env_grid.py + test_train.py
# from 311 s to 189 s on 2 cores. Subprocesses inherit it; a flag set by the user stays.
for _flag in ("--xla_backend_optimization_level=0", "--xla_llvm_disable_expensive_passes=true"):
    if _flag.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _flag).strip()
import jax  # noqa: E402

# Tests compile the same small programs many times (and in subprocesses): share them.
CACHE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".pytest_cache", "jax")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", CACHE)
jax.config.update("jax_compilation_cache_dir", CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

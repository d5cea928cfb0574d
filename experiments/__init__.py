"""Studies built on ppo_mjx: sweeps, co-optimization, fall detection, benchmarks, reports.

Every module here is an entry point (`python -m experiments.NAME`), so importing the package
sets the process flags (`ppo_mjx.process.configure`) before mujoco and jax load.
"""

from ppo_mjx import process

process.configure()

"""Studies built on ppo_mjx: sweeps, co-optimization, fall detection, benchmarks, reports."""

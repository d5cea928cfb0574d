"""GPU benchmarks (`python -m experiments.bench`); see experiments/bench/__main__.py."""

"""`python -m experiments.co_optimization`."""

from experiments.co_optimization.command import main
from ppo_mjx import cli

cli.command(main)

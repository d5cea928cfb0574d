"""`python -m experiments.sweep`."""

from experiments.sweep.command import main
from ppo_mjx import cli

cli.command(main)

"""`python -m experiments.sweep PARAM`: a hyperparameter study whose whole grid x seeds
trains as one compiled, vmapped program (sharded across devices when there are several).

    python -m experiments.sweep gamma                    # the default study: preset pendulum_pump, 5 x 3 runs
    python -m experiments.sweep gamma --env pendulum --seeds 4 --out runs/gamma
    python -m experiments.sweep scheduler_preprocessor --preset reach_skrl --seeds 5
    python -m experiments.sweep reward_weights.lifting_object --values 5,15,30 --env franka_lift
    python -m experiments.sweep --grid reward_weights.lifting_object=5,15 entropy_coef=0.001,0.006 --env franka_lift
    python -m experiments.sweep --list [--env NAME]

A parameter is a PPOConfig field (or alias) or an env option of the env (`--list --env
NAME`): reward weights, thresholds and physical parameters are traced like the config's
traced fields, so a grid mixing them is still one program.

Writes to --out: config.json (every grid point's config), metrics.csv (per point, seed
and update), learning_curve.png (mean +- std over seeds), tb/<point>/ (TensorBoard),
checkpoints/ (final params of every point; `ppo_mjx.load_policy(out, index=best)`),
best.json and summary.md. A static parameter (shapes, loop counts) cannot be vmapped:
each value is then its own compiled program, run one after another, in out/<value>/.
"""

from experiments.sweep.analysis import as_number, evidence, summarize, takeaway
from experiments.sweep.command import main
from experiments.sweep.grid import (
    DEFAULT_GRIDS,
    DEFAULT_PRESET,
    STUDIES,
    WORDS,
    grid_for,
    is_static,
    list_text,
    options_markdown,
    parse_axes,
    parse_values,
    point_label,
    product_grid,
    resolve_axis,
)
from experiments.sweep.outputs import summary_markdown, write_outputs
from experiments.sweep.train import PartsError, grid_configs, sweep, train_grid

__all__ = [
    "DEFAULT_GRIDS",
    "DEFAULT_PRESET",
    "STUDIES",
    "WORDS",
    "PartsError",
    "as_number",
    "evidence",
    "grid_configs",
    "grid_for",
    "is_static",
    "list_text",
    "main",
    "options_markdown",
    "parse_axes",
    "parse_values",
    "point_label",
    "product_grid",
    "resolve_axis",
    "summarize",
    "summary_markdown",
    "sweep",
    "takeaway",
    "train_grid",
    "write_outputs",
]

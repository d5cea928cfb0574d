"""The co-optimization study's settings: per env the varied mass, its ranges and metrics
(SPECS), the three training settings (SETTINGS), the table's rows and the base config."""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.common import tiny_config
from ppo_mjx import presets
from ppo_mjx.config import PPOConfig

SPECS: dict[str, dict[str, Any]] = {
    "pendulum": dict(
        param="mass",
        unit="kg",
        train_range=(0.1, 1.0),
        low=0.1,
        high=1.0,
        sweep=list(np.round(np.linspace(0.1, 1.5, 15), 6)),
        tiny_sweep=[0.1, 0.55, 1.0, 1.5],
        # (metric key, label, "lower"/"higher" is better); the first two are the report's columns
        metrics=[("reset_time_s", "reset time (s)", "lower"), ("return", "cumulative reward", "higher")],
        extra_metrics=[("success", "success rate", "higher")],
        curve_metric="reset_time_s",
        preset="pendulum_gpu",
        overrides={},
        eval_envs=64,
        # Unity report's table (ten runs, "approximated average"): (reset time s, cumulative reward)
        report={
            ("fixed", "low"): (17, 78),
            ("co_opt", "low"): (19, 75),
            ("co_opt", "high"): (20, 66),
            ("fixed", "high"): (31, 45),
            ("random_blind", "high"): (28, 49),
        },
    ),
    "biped": dict(
        param="torso_mass",
        unit="kg",
        train_range=(5.0, 15.0),
        low=5.0,
        high=15.0,
        sweep=list(np.round(np.linspace(5.0, 20.0, 16), 6)),
        tiny_sweep=[5.0, 10.0, 15.0, 20.0],
        metrics=[("distance", "distance (m)", "higher"), ("return", "cumulative reward", "higher")],
        extra_metrics=[("time_upright", "time upright (s)", "higher")],
        curve_metric="distance",
        preset="biped_gpu",
        # biped_gpu (4096 envs, 200M steps) resized for the study: 1024 envs and 4M steps per
        # seed. Measured on one H100 with 5 seeds: every setting walks 50-140 m and the
        # study took ~5 min (GPU shared); 10 seeds (10240 envs per program) should take ~6.
        overrides={"total_steps": 4_000_000, "num_envs": 1024},
        eval_envs=32,
        report={},
    ),
}
SETTINGS = {  # key -> (report number, description, random mass?, mass input?)
    "co_opt": ("(1)", "random mass, mass input (co-optimization)", True, True),
    "fixed": ("(2)", "fixed low mass, no mass input", False, False),
    "random_blind": ("(5)", "random mass, no mass input (extra)", True, False),
}
ROWS = [("fixed", "low"), ("co_opt", "low"), ("co_opt", "high"), ("fixed", "high"), ("random_blind", "high")]
TINY_SEEDS, TINY_EVAL_ENVS, GPU_SEEDS = 2, 4, 10


def default_config(env_name: str, tiny: bool = False, preset: str | None = None, **overrides) -> PPOConfig:
    """The study's base config: the env's GPU preset (with the study's sizing), or the tiny one."""
    spec = SPECS[env_name]
    base = presets.get(preset or spec["preset"])
    if base.env != env_name:
        raise ValueError(f"preset {preset!r} is for env {base.env!r}, not {env_name!r}")
    cfg = base.build_config(**({} if preset else spec["overrides"]))
    if tiny:
        cfg = cfg.with_overrides(tiny_config(4))
    return cfg.with_overrides(overrides).validate()


def setting_options(env_name: str, setting: str, env_options: dict | None = None) -> dict:
    """Env options of one setting: the study parameter random/fixed, observe_params on/off."""
    spec = SPECS[env_name]
    _, _, random_mass, observe = SETTINGS[setting]
    opts = dict(env_options or {})
    if spec["param"] in opts or "observe_params" in opts:
        raise ValueError(f"{spec['param']!r} and 'observe_params' are set by the study; do not pass them")
    opts[spec["param"]] = list(spec["train_range"]) if random_mass else spec["low"]
    opts["observe_params"] = observe
    return opts

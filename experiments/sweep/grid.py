"""A sweep's grid: the default grids and studies, axis names and aliases, value parsing,
and what can be swept (`--list`)."""

from __future__ import annotations

import numpy as np

import envs
from ppo_mjx import cli, presets, runner
from ppo_mjx.config import ALIASES, PPOConfig

# Default grids spanning the reports' ranges (Unity report's "typical range" appendix).
DEFAULT_GRIDS: dict[str, list] = {
    "gamma": [0.8, 0.9, 0.95, 0.99, 0.995],
    "gae_lambda": [0.9, 0.93, 0.95, 0.98],
    "learning_rate": [1e-5, 3e-5, 1e-4, 3e-4, 1e-3],
    "clip_ratio": [0.1, 0.2, 0.3],
    "entropy_coef": [1e-4, 1e-3, 1e-2],
    "value_clip": [0.0, 0.1, 0.2, 0.5],
    "value_coef": [0.5, 1.0, 2.0],
    "kl_threshold": [0.0, 0.01, 0.02, 0.05],
    "max_grad_norm": [0.0, 0.5, 1.0, 5.0],
    "kl_target": [0.005, 0.01, 0.02],
    "lr_schedule": ["constant", "linear", "kl_adaptive"],
    "normalize_obs": [False, True],
    "normalize_value": [False, True],
    "reward_scale": [0.01, 0.1, 1.0],
    "bootstrap_truncation": [False, True],
    # static: one compiled program per value
    "num_envs": [256, 1024, 4096],
    "rollout_length": [16, 24, 32, 64],
    "num_epochs": [3, 5, 8],
    "num_minibatches": [2, 4, 8],
    "policy_hidden": ["64,64", "128,128", "256,128,64"],
    "value_hidden": ["64,64", "128,128", "256,128,64"],
}
# What `python -m experiments.sweep PARAM` trains without --preset or --env: a task whose
# outcome depends on the learner's settings within minutes on a CPU (at the env's default
# 0.1 kg, every γ swings the pendulum up from the first updates).
DEFAULT_PRESET = "pendulum_pump"
# Named studies: a product grid over several fields.
STUDIES: dict[str, dict[str, list]] = {
    "scheduler_preprocessor": {"lr_schedule": ["constant", "kl_adaptive"], "normalize_obs": [False, True]},
}
WORDS = {"gamma": "γ", "gae_lambda": "λ", "learning_rate": "η", "clip_ratio": "ε", "entropy_coef": "entropy"}


def product_grid(axes: dict[str, list]) -> dict[str, list]:
    """{field: [values]} per axis -> {field: [value per point]} over their product, the last
    axis fastest."""
    names = list(axes)
    mesh = np.array(np.meshgrid(*[np.arange(len(axes[n])) for n in names], indexing="ij")).reshape(len(names), -1)
    return {n: [axes[n][i] for i in mesh[k]] for k, n in enumerate(names)}


def resolve_axis(param: str, env: str | None = None) -> str:
    """A grid axis' key: the PPOConfig field of a name or alias, or an env option of `env`
    ("lift_height", "mass", "reward_weights.TERM"). Unknown names raise listing the valid ones."""
    try:
        return PPOConfig.resolve(param)
    except ValueError:
        pass
    if env is not None:
        cls = envs.get_class(env)
        if param.startswith("reward_weights."):
            term = param.split(".", 1)[1]
            if term in cls.REWARD_WEIGHTS:
                return param
            raise ValueError(f"unknown reward term {term!r} of env {env!r}; terms: {sorted(cls.REWARD_WEIGHTS)}")
        if param in envs.option_names(env) and param != "reward_weights":
            return param
    env_names = (
        (
            f"; env options of {env!r}: {sorted(envs.option_names(env) - {'reward_weights'})} and "
            f"reward_weights.TERM for TERM in {sorted(envs.get_class(env).REWARD_WEIGHTS)}"
        )
        if env
        else ""
    )
    known = (
        list(PPOConfig.traced_fields() + PPOConfig.static_fields())
        + list(ALIASES)
        + list(STUDIES)
        + (sorted(envs.option_names(env)) if env else [])
    )
    raise ValueError(
        f"unknown sweep parameter {param!r}{cli.did_you_mean(param, known)}; config fields: {sorted(PPOConfig.traced_fields() + PPOConfig.static_fields())} "
        f"(aliases: {sorted(ALIASES)}), studies: {sorted(STUDIES)}{env_names}"
    )


def is_static(key: str, env: str) -> bool:
    """Whether grid key `key` (resolved) fixes the program's structure: one program per value."""
    return key in PPOConfig.static_fields() if runner.is_config_field(key) else not envs.get_class(env).is_traced(key)


def grid_for(param: str, values: list | None, env: str | None = None) -> dict[str, list]:
    """{key: [value per point]} for a config field/alias, an env option of `env`, or a named study."""
    if param in STUDIES:
        return product_grid(STUDIES[param])
    field = resolve_axis(param, env)
    if values is None:
        if field not in DEFAULT_GRIDS:
            raise ValueError(f"no default grid for {field!r}; pass --values")
        values = DEFAULT_GRIDS[field]
    if not values:
        raise ValueError(f"the grid of {field!r} is empty; pass --values V1,V2,...")
    return {field: list(values)}


def parse_axes(texts: list[str], env: str) -> dict[str, list]:
    """--grid KEY=V1,V2 ... -> their product grid {key: [value per point]}."""
    axes = {}
    for text in texts:
        key, sep, values = text.partition("=")
        if not sep or not values:
            raise ValueError(f"--grid expects KEY=V1,V2,..., got {text!r}")
        field = resolve_axis(key, env)
        if field in axes:
            raise ValueError(f"--grid names {field!r} twice")
        axes[field] = parse_values(field, values)
    return product_grid(axes)


def parse_values(field: str, text: str) -> list:
    """Comma-separated grid values (";"-separated for the hidden sizes, whose values hold commas)."""
    if field in ("policy_hidden", "value_hidden"):
        return [v.replace("x", ",") for v in text.split(";") if v]
    if not text:
        return []
    parts = text.split(",")
    for i, v in enumerate(parts, 1):
        if not v.strip():
            raise ValueError(f"--values {text!r}: element {i} is empty; allowed: comma-separated values")
        if (why := cli.unusable_number(v)) is not None:
            raise ValueError(f"--values {text!r}: element {i} is invalid: {why}; allowed: a finite number or a name")
    return [cli.parse_value(v) for v in parts]


def list_text(env: str | None = None) -> str:
    """Every sweepable config field with its kind and default grid; with `env`, also every
    option of that env with its kind and default."""
    lines = ["parameter            kind    default grid"]
    for field, values in DEFAULT_GRIDS.items():
        kind = "static" if field in PPOConfig.static_fields() else "traced"
        lines.append(f"{field:20s} {kind:7s} {', '.join(map(str, values))}")
    for name, fields in STUDIES.items():
        lines.append(f"{name:20s} study   " + " x ".join(f"{k} {v}" for k, v in fields.items()))
    if env is None:
        lines += ["", "env options: --list --env NAME (envs: " + ", ".join(envs.names()) + ")"]
        return "\n".join(lines)
    rows = envs.describe_options(env)
    width = max(len(r[0]) for r in rows)
    lines += [
        "",
        f"env options of {env} (traced: swept inside one program; static: one program per value)",
        f"{'option':{width}s} kind    default",
    ]
    lines += [f"{name:{width}s} {kind:7s} {runner.format_value(default)}" for name, kind, default in rows]
    return "\n".join(lines)


def options_markdown() -> str:
    """docs/options.md: every preset, every sweepable config field, and every env's options,
    each with its kind (traced: varies inside one program; static: one program per value) and
    default, generated from the code (`python -m experiments.sweep --list --markdown docs/options.md`)."""
    lines = [
        "# Presets, config fields and env options",
        "",
        "Generated by `python -m experiments.sweep --list --markdown docs/options.md` "
        "(a test checks it is current). *Traced* values vary inside one compiled program; "
        "*static* ones run one program per value.",
        "",
        "## Presets (`--preset NAME`)",
        "",
        "| preset | env | description |",
        "|---|---|---|",
    ]
    lines += [f"| `{n}` | {p.env} | {p.description} |" for n, p in presets.PRESETS.items()]
    lines += [
        "",
        "## Config fields (`--set FIELD=V`, sweep axes)",
        "",
        "| field | kind | default | default grid |",
        "|---|---|---|---|",
    ]
    default = PPOConfig()
    for field in PPOConfig.traced_fields() + PPOConfig.static_fields():
        kind = "static" if field in PPOConfig.static_fields() else "traced"
        grid = ", ".join(map(str, DEFAULT_GRIDS.get(field, []))) or "–"
        lines.append(f"| `{field}` | {kind} | {runner.format_value(getattr(default, field))} | {grid} |")
    for env in envs.names():
        lines += [
            "",
            f"## Env options of `{env}` (`--set OPTION=V`, sweep axes)",
            "",
            "| option | kind | default |",
            "|---|---|---|",
        ]
        lines += [f"| `{n}` | {k} | {runner.format_value(d)} |" for n, k, d in envs.describe_options(env)]
    return "\n".join(lines) + "\n"


def point_label(grid: dict[str, list], i: int, sep: str = ",") -> str:
    """Grid point i as "field=value,field=value" (a run directory's name; sep=", " for prose)."""
    return sep.join(f"{k}={runner.format_value(v[i])}" for k, v in grid.items())

"""GPU benchmarks (`python -m experiments.bench`); see experiments/bench/__main__.py."""

from __future__ import annotations

import datetime

import jax

from ppo_mjx import presets
from ppo_mjx.config import PPOConfig

# the preset each env is benchmarked with (the fused section's goal uses the skrl presets)
ENV_PRESETS = {
    "pendulum": "pendulum_gpu",
    "biped": "biped_gpu",
    "franka_reach": "reach_skrl",
    "franka_lift": "lift_skrl",
}


def device_info() -> dict:
    """The device, library versions and start time (UTC) that results are stamped with; the
    time tells two runs of one day apart when `--merge` labels rows from earlier runs."""
    import mujoco

    d = jax.devices()[0]
    return {
        "device": getattr(d, "device_kind", d.platform),
        "platform": d.platform,
        "num_devices": len(jax.devices()),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "mujoco_mjx": _version("mujoco-mjx"),
        "brax": _version("brax"),
        "date": datetime.date.today().isoformat(),
        "started": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }


def _version(pkg: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(pkg)
    except PackageNotFoundError:
        return "not installed"


def bench_config(
    env_name: str, num_envs: int, quick: bool, brax_matched: bool = False, preset: str | None = None
) -> PPOConfig:
    """The env's benchmark config (`preset`, default ENV_PRESETS) at `num_envs`; `quick`: tiny
    networks and rollouts (CPU smoke runs); `brax_matched`: without the features Brax's PPO lacks."""
    cfg = presets.get(preset or ENV_PRESETS[env_name]).build_config(num_envs=num_envs)
    if quick:
        cfg = cfg.replace(rollout_length=8, num_minibatches=2, num_epochs=1, policy_hidden=(16,), value_hidden=(16,))
    if brax_matched:  # Brax's PPO has no value scaler, value clipping or KL-adaptive schedule
        cfg = cfg.replace(normalize_value=False, value_clip=0.0, lr_schedule=0)
    return cfg

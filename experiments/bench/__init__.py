"""GPU benchmarks (`python -m experiments.bench`); see experiments/bench/__main__.py."""
from __future__ import annotations

import datetime

import jax


def device_info() -> dict:
    """The device, library versions and start time (UTC) that results are stamped with; the
    time tells two runs of one day apart when `--merge` labels rows from earlier runs."""
    import mujoco

    d = jax.devices()[0]
    return {"device": getattr(d, "device_kind", d.platform), "platform": d.platform, "num_devices": len(jax.devices()),
            "jax": jax.__version__, "mujoco": mujoco.__version__, "mujoco_mjx": _version("mujoco-mjx"),
            "brax": _version("brax"), "date": datetime.date.today().isoformat(),
            "started": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}


def _version(pkg: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(pkg)
    except PackageNotFoundError:
        return "not installed"

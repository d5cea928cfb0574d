"""Per-seed statistics for the studies: the mean with its 95% t-interval (tests: experiments.claims)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def ci95(samples) -> dict:
    """Mean and 95% CI half-width over the finite samples: t_{0.975, n-1} * s / sqrt(n)."""
    x = np.asarray(samples, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return {"mean": float("nan"), "ci": float("nan"), "n": 0, "std": float("nan")}
    std = float(x.std(ddof=1)) if n > 1 else float("nan")
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else float("nan")
    return {"mean": float(x.mean()), "ci": half, "n": n, "std": std}

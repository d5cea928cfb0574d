"""Per-seed statistics for the studies: mean with a 95% CI, and Welch's t-test."""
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


def welch_p(a, b) -> float:
    """Two-sided Welch t-test p-value between two sets of per-seed values (NaN if undefined)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2 or (a.std() == 0 and b.std() == 0):
        return float("nan")
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)

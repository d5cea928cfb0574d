"""What the co-optimization study computes from its runs: comparisons over seeds, each
setting's convergence and stability, the training claims."""

from __future__ import annotations

import numpy as np

from experiments import claims as claims_lib
from experiments.common import wall_per_update
from experiments.stats import ci95
from ppo_mjx import logs, runner


def compare(a: dict, b: dict, better: str) -> dict:
    """The claim "`a` does better than `b`" (per-seed dicts with mean/ci/per_seed; the same seeds,
    so paired by seed): `claims.arms`'s effect, CI and p, and whether the two 95% CIs overlap.
    Its verdict comes from `claims.decide` over all claims of the study."""
    ma, mb = a["mean"], b["mean"]
    lo_a, hi_a, lo_b, hi_b = ma - a["ci"], ma + a["ci"], mb - b["ci"], mb + b["ci"]
    overlap = bool(not (hi_a < lo_b or hi_b < lo_a)) if np.isfinite(a["ci"]) and np.isfinite(b["ci"]) else None
    return {**claims_lib.tested("arms", a=a["per_seed"], b=b["per_seed"], better=better), "ci_overlap": overlap}


def smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis, ignoring NaNs (NaN until a value exists)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    c = np.cumsum(np.where(ok, x, 0.0), -1)
    k = np.cumsum(ok, -1).astype(float)
    pad = lambda a: np.concatenate([np.zeros(a.shape[:-1] + (1,)), a], -1)
    c, k = pad(c), pad(k)
    idx = np.arange(x.shape[-1]) + 1
    lo = np.maximum(idx - window, 0)
    num, den = c[..., idx] - c[..., lo], k[..., idx] - k[..., lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.nan)


def convergence(result: runner.Result, fraction: float = 0.9) -> dict:
    """Per seed: env steps and wall-clock until the training return, smoothed by a trailing
    moving average over 5% of the updates, reaches `fraction` of its own final return (final =
    mean of the last 10% of updates; for a negative final, final - (1 - fraction) |final|) and
    stays there to the end. "Stays" makes it robust to early overshoots: while few episodes
    have finished, the mean return is biased towards the short (e.g. quickly successful) ones."""
    ret = result.metrics["episode_return"][0]  # [S, U]
    S, U = ret.shape
    steps = result.metrics["env_steps"][0, 0]
    wall = wall_per_update(result)
    sm = smooth(ret, max(1, U // 20))
    final = logs.nanmean(ret[:, -max(1, U // 10) :], -1)
    out_steps, out_wall, targets, updates = [], [], [], []
    for s in range(S):
        if not np.isfinite(final[s]):
            out_steps.append(float("nan")), out_wall.append(float("nan")), targets.append(float("nan"))
            updates.append(None)
            continue
        target = final[s] - (1.0 - fraction) * abs(final[s])
        below = ~(sm[s] >= target)  # NaN (no episode finished yet) counts as below
        hit = (int(np.flatnonzero(below)[-1]) + 1) if below.any() else 0
        targets.append(float(target))
        updates.append(hit if hit < U else None)
        out_steps.append(float(steps[hit]) if hit < U else float("nan"))
        out_wall.append(float(wall[hit]) if hit < U else float("nan"))
    return {
        "fraction": fraction,
        "target_return": targets,
        "final_return": [float(v) for v in final],
        "update": updates,
        "steps": {**ci95(out_steps), "per_seed": out_steps},
        "wall_s": {**ci95(out_wall), "per_seed": out_wall},
        "total_wall_s": float(result.wall_s),
    }


def instability(result: runner.Result, conv: dict) -> list[float]:
    """Per seed: the mean |change| of the training return from one update to the next, up to
    its convergence update (`convergence`), as a fraction of |its final return| (NaN when it
    converged within 2 updates or never)."""
    ret = result.metrics["episode_return"][0]  # [S, U]
    out = []
    for s, (hit, final) in enumerate(zip(conv["update"], conv["final_return"])):
        before = ret[s, : (hit or 0) + 1]
        ok = before[np.isfinite(before)]
        out.append(float(np.mean(np.abs(np.diff(ok))) / abs(final)) if hit and ok.size > 2 and final else float("nan"))
    return out


def training_claims(results: dict[str, runner.Result], conv: dict) -> list[dict]:
    """Report 2's claims about the training curves of (1) co_opt and (2) fixed, seed paired
    with seed (undecided until `claims.decide`)."""
    co, fixed = conv["co_opt"], conv["fixed"]
    unstable = {k: instability(results[k], conv[k]) for k in ("co_opt", "fixed")}
    return [
        {
            **claims_lib.tested("arms", a=co["steps"]["per_seed"], b=fixed["steps"]["per_seed"], better="lower"),
            "unit": "env steps to 90% of the final return",
            "claim": "co-optimization (1) converges faster than (2) (the report: ~20%, 25 vs 34 min)",
        },
        {
            **claims_lib.tested("arms", a=unstable["co_opt"], b=unstable["fixed"], better="higher"),
            "unit": "mean |return change| per update before convergence / |final return|",
            "claim": "co-optimization's learning is less stable before convergence",
        },
        {
            **claims_lib.tested("arms", a=co["final_return"], b=fixed["final_return"], better="higher"),
            "unit": "final training return",
            "claim": "co-optimization converges to a slightly higher reward",
        },
    ]


def speedup(conv: dict) -> dict:
    """Co-optimization's convergence relative to the fixed-mass policy (report: ~20% faster)."""
    a, b = conv.get("co_opt"), conv.get("fixed")
    if not a or not b:
        return {}
    ratio = lambda k: a[k]["mean"] / b[k]["mean"] if b[k]["mean"] else float("nan")
    return {"steps_ratio_co_opt_over_fixed": ratio("steps"), "wall_ratio_co_opt_over_fixed": ratio("wall_s")}

"""What a sweep concludes: per-point finals and thresholds over seeds, the tests of its
registered claims, and the takeaway."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats as scipy_stats

from experiments import claims
from experiments.stats import ci95
from experiments.sweep.grid import WORDS, point_label
from ppo_mjx import logs, runner
from ppo_mjx.config import SCHEDULES


def summarize(grid: dict[str, list], metrics: dict[str, np.ndarray], threshold: float | None = None) -> dict:
    """Final return/success per point (mean/std over seeds, last 10% of updates), steps to
    threshold, the best point, diverged points (with their diverged seeds, from which env
    step, and the finite seeds' return), a one-line takeaway computed from the data, and
    "test": the tests behind the takeaway (see `evidence`), whose text ends the takeaway."""
    ret = metrics["episode_return"]  # [P, S, U]
    P, S, U = ret.shape
    tail = max(1, U // 10)
    final = logs.nanmean(ret[..., -tail:], -1)  # [P, S]
    # diverged: a loss went non-finite (a NaN return alone only means no episode has finished yet)
    finite_loss = np.isfinite(metrics["value_loss"]) & np.isfinite(metrics["policy_loss"])  # [P, S, U]
    bad_seed = ~finite_loss.all(-1)  # [P, S]
    diverged = [p for p in range(P) if bad_seed[p].any()]
    final_mean = np.array([logs.nanmean(final[p]) if p not in diverged else np.nan for p in range(P)])
    success = metrics.get("success")
    final_success = logs.nanmean(success[..., -tail:], -1) if success is not None else None
    best = (
        int(np.nanargmax(np.where(np.isfinite(final_mean), final_mean, -np.inf)))
        if np.isfinite(final_mean).any()
        else 0
    )
    if threshold is None and np.isfinite(final_mean).any():
        lo = logs.nanmean(ret[..., : max(1, U // 20)])
        threshold = (
            float(lo + 0.8 * (np.nanmax(final_mean) - lo)) if np.isfinite(lo) else float(0.8 * np.nanmax(final_mean))
        )
    steps = metrics["env_steps"][0, 0]
    seed_mean = logs.nanmean(ret, 1)  # [P, U]
    to_threshold = []
    for p in range(P):
        hit = np.flatnonzero(seed_mean[p] >= threshold) if threshold is not None else []
        to_threshold.append(float(steps[hit[0]]) if len(hit) else None)
    points = []
    for p in range(P):
        spread = ci95(final[p]) if p not in diverged else {"std": float("nan"), "ci": float("nan"), "n": 0}
        points.append(
            {
                "values": {k: v[p] for k, v in grid.items()},
                "final_return_mean": float(final_mean[p]),
                "final_return_std": spread["std"],  # sample std (ddof 1)
                "final_return_ci95": spread["ci"],  # t-interval half-width
                "n_seeds": spread["n"],
                "final_return_per_seed": [
                    float(v) if not bad_seed[p, s_] else float("nan") for s_, v in enumerate(final[p])
                ],
                "steps_to_threshold_per_seed": [_first_reach(ret[p, s_], steps, threshold) for s_ in range(S)],
                "final_success": float(logs.nanmean(final_success[p]))
                if final_success is not None and p not in diverged
                else None,
                "steps_to_threshold": to_threshold[p],
                "diverged": p in diverged,
            }
        )
        if p in diverged:  # which seeds, from when, and what the others reached
            points[-1].update(
                {
                    "diverged_seeds": [int(i) for i in np.flatnonzero(bad_seed[p])],
                    "diverged_from_env_steps": float(steps[np.flatnonzero(~finite_loss[p].all(0))[0]]),
                    "finite_seeds_return_mean": float(logs.nanmean(final[p][~bad_seed[p]])),
                    "finite_seeds_return_std": ci95(final[p][~bad_seed[p]])["std"],
                }
            )
    text, direction = takeaway(grid, final_mean, best)
    steps_to = np.array([[np.nan if v is None else v for v in pt["steps_to_threshold_per_seed"]] for pt in points])
    tested = np.where(bad_seed | np.isin(np.arange(P), diverged)[:, None], np.nan, final)  # diverged points: out
    test = evidence(grid, tested, steps_to, float(steps[-1]), best)
    return {
        "points": points,
        "best_point": best,
        "threshold": threshold,
        "diverged": diverged,
        "env_steps_total": float(steps[-1]),
        "takeaway": text + test.pop("text"),
        "direction": direction,
        "test": test,
    }


def _first_reach(curve: np.ndarray, steps: np.ndarray, threshold: float | None) -> float | None:
    """Env steps at which one seed's return curve [U] first reaches `threshold` (None: never)."""
    hit = np.flatnonzero(curve >= threshold) if threshold is not None else []
    return float(steps[hit[0]]) if len(hit) else None


def evidence(grid: dict[str, list], final: np.ndarray, steps_to: np.ndarray, budget: float, best: int) -> dict:
    """The tests behind a takeaway, with the verdict rule of report claims (`experiments.claims`,
    Holm over the tests of this sweep): on one numeric axis of 3+ points, the trend of the final
    return over the grid (slope per grid step, seeds as blocks) and of the env steps to the
    threshold (a seed that never reached it counts the whole run); on any grid, the best point
    against the runner-up (paired by seed). final, steps_to [P, S].
    -> {"tests": [named, decided claim records], "text"} (no tests: an empty list and no text)."""
    mean = logs.nanmean(final, 1)
    ranked = [int(p) for p in np.argsort(-np.where(np.isfinite(mean), mean, -np.inf)) if np.isfinite(mean[p])]
    tests = []  # each: (its test, what a verdict says: agrees / disagrees / neither; the claim is the first)
    field = next(iter(grid))
    numeric = len(grid) == 1 and all(_is_number(v) for v in grid[field])
    if numeric and len(ranked) >= 3:
        order = sorted(ranked, key=lambda p: as_number(grid[field][p]))
        x = [as_number(grid[field][p]) for p in order]
        word = WORDS.get(field, field)
        tests.append(
            (
                {
                    **claims.tested("trend", x=x, y=final[order], direction="higher"),
                    "name": "return",
                    "unit": "per grid step",
                },
                (
                    f"the final return rises with {word}",
                    f"the final return falls with {word}",
                    f"no significant trend of the final return in {word}",
                ),
            )
        )
        if np.isfinite(steps_to[order]).any():
            tests.append(
                (
                    {
                        **claims.tested(
                            "trend", x=x, y=-np.nan_to_num(steps_to[order], nan=budget), direction="higher"
                        ),
                        "name": "speed",
                        "unit": "env steps fewer per grid step",
                    },
                    (
                        f"higher {word} reaches the threshold in fewer env steps",
                        f"higher {word} needs more env steps to the threshold",
                        f"no significant trend of the env steps to the threshold in {word}",
                    ),
                )
            )
    if len(ranked) >= 2:
        other, versus = ranked[1], point_label(grid, ranked[1], ", ")
        tests.append(
            (
                {
                    **claims.tested("arms", a=final[best], b=final[other], better="higher"),
                    "name": "best",
                    "versus": other,
                    "unit": "final return",
                    "claim": f"{point_label(grid, best, ', ')} beats the runner-up {versus}",
                },  # names the best
                (
                    f"the best beats the runner-up ({versus})",
                    f"the runner-up ({versus}) beats the best",
                    f"the best is not distinguishable from the runner-up ({versus})",
                ),
            )
        )
    tests = [{"claim": says[0], **t, "says": says} for t, says in tests]
    if not tests:
        return {"tests": [], "text": ""}
    tests = claims.decide(tests)

    def line(t):
        agrees, disagrees, neither = t["says"]
        what = {"agrees": agrees, "disagrees": disagrees}.get(t["verdict"], neither)
        num = claims.num
        return (
            f"{what}: {num(t['effect'])} {t['unit']} (95% CI {num(t['ci'][0])} to {num(t['ci'][1])}, "
            f"n = {t['n']}, p = {num(t['p'])}, Holm {num(t['p_holm'])})"
        )

    return {"tests": tests, "text": f". Tests (Holm over {len(tests)}): " + "; ".join(line(t) for t in tests)}


def _is_number(v: Any) -> bool:
    try:
        as_number(v)
        return not isinstance(v, bool)
    except (TypeError, ValueError):
        return False


def takeaway(grid: dict[str, list], final_mean: np.ndarray, best: int) -> tuple[str, str]:
    """(one-line takeaway, direction) from final returns. Direction: "higher" / "lower" (the best
    point is an end of the grid and |Spearman ρ| ≥ 0.5), "middle" (the best is inside the
    grid), "none" (the best is an end but there is no trend), "best" (several fields)."""
    fields = list(grid)
    ok = np.isfinite(final_mean)
    best_desc = point_label(grid, best, ", ")
    if len(fields) > 1 or ok.sum() < 2:
        return f"best: {best_desc} (final return {final_mean[best]:.3g})", "best"
    field = fields[0]
    word = WORDS.get(field, field)
    vals = np.array([as_number(v) for v in grid[field]], dtype=float)
    order = np.argsort(vals)
    v, r = vals[order][ok[order]], final_mean[order][ok[order]]
    rho = _spearman(v, r)
    lo_txt = f"{r[0]:.3g} at {word}={runner.format_value(v[0])}"
    hi_txt = f"{r[-1]:.3g} at {word}={runner.format_value(v[-1])}"
    at_end = best in (order[ok[order]][0], order[ok[order]][-1])
    if at_end and abs(rho) >= 0.5:
        direction = "higher" if rho > 0 else "lower"
        text = f"{direction} {word} was better: final return {lo_txt} vs {hi_txt} (Spearman ρ = {rho:+.2f}); best {best_desc}"
        return text, direction
    if at_end:
        return (
            f"no clear trend in {word} (Spearman ρ = {rho:+.2f}): best {best_desc} "
            f"(final return {final_mean[best]:.3g}; {lo_txt}, {hi_txt})"
        ), "none"
    return f"a middle {word} was best: {best_desc} (final return {final_mean[best]:.3g}; {lo_txt}, {hi_txt})", "middle"


def as_number(v: Any) -> float:
    if isinstance(v, str):
        return float(SCHEDULES.get(v, v))
    return float(v)


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation, ties averaged; 0 when either side is constant."""
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return 0.0
    return float(scipy_stats.spearmanr(x, y).statistic)

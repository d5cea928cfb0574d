"""A report's claims, each tested as it is stated, with one verdict rule for all of them.

Two kinds of claim:
  trend   "higher γ helped": the slope of the per-seed final return on the grid step (the
          value's rank), each seed's own mean removed first (seeds are blocks: every point
          shares them); t-test of the slope, df = P·S − S − 1.
  arms    "low ε helped" (the lowest value against the highest), "the KL-adaptive scheduler
          helped" (its arm against the other): the difference of means, paired by seed when
          both arms have the same seeds (paired t-test), else Welch's.

  best    "red performs the best": one arm against each alternative (`arms`, paired by
          seed); an intersection-union test: it agrees only if it beats every one (the
          claim's p is the largest of theirs), and it is refuted if any alternative beats it
          (the smallest such p, times the number of alternatives: Bonferroni).
  spread  "tuning loses its effect with fall detection": per seed, the spread (sample sd)
          of the settings' values in one condition against the other (paired by seed).
  logrank "fall detection makes training faster": per seed, the wall-clock to a threshold,
          censored where a seed never reached it; the log-rank test, so a seed that never
          got there counts as "not yet at its run's end", not as a made-up time.

Verdict, over the claims of one report together (Holm's step-down adjustment of their p):
  agrees        adjusted p < 0.05 and the effect points the claimed way;
  disagrees     adjusted p < 0.05 and it points the other way;
  inconclusive  otherwise (also when the test is undefined: fewer than 2 seeds, no spread).
Every claim carries its effect, the effect's 95% CI, n, p and the adjusted p.

A claim made with `tested(kind, **inputs)` also keeps the per-seed inputs of its test, so a
published verdict can be recomputed from its record alone (`recompute`); the studies write
those records, and `experiments.report2` commits them under docs/data/.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import stats

ALPHA = 0.05


def _result(effect: float, ci_half: float, p: float, n: int, direction: int, test: str, unit: str) -> dict:
    """A claim's test: effect (sign per the claim's own direction: > 0 is the claimed way), CI, p."""
    return {
        "test": test,
        "effect": float(effect),
        "ci": [float(effect - ci_half), float(effect + ci_half)],
        "p": float(p),
        "n": int(n),
        "direction": int(direction),
        "unit": unit,
    }


def trend(x: Sequence[float], y: np.ndarray, direction: str) -> dict:
    """Claim "higher (or lower) x helped": y [P, S] per point and seed, x [P] the grid values.
    Effect: the change of y per grid step (x's rank), in the claimed direction's sign."""
    y = np.asarray(y, float)
    rank = np.argsort(np.argsort(np.asarray(x, float))).astype(float)
    keep = np.isfinite(y).all(0)  # seeds finite at every point (a diverged seed drops out)
    y = y[:, keep]
    P, S = y.shape
    sign = 1 if direction == "higher" else -1
    if S < 2 or P < 2:
        return _result(float("nan"), float("nan"), float("nan"), S, sign, "trend", "per grid step")
    yc = (y - y.mean(0, keepdims=True)).ravel()  # seed effects removed
    xc = np.repeat(rank - rank.mean(), S)
    sxx = float((xc**2).sum())
    slope = float((xc * yc).sum() / sxx)
    df = P * S - S - 1
    resid = yc - slope * xc
    se = math.sqrt(float((resid**2).sum()) / df / sxx) if df > 0 else float("nan")
    if not se > 0:
        return _result(sign * slope, float("nan"), float("nan"), S, sign, "trend", "per grid step")
    t = slope / se
    p = 2 * stats.t.sf(abs(t), df)
    return _result(sign * slope, stats.t.ppf(0.975, df) * se, p, S, sign, "trend", "per grid step")


def arms(a: Sequence[float], b: Sequence[float], better: str = "higher", paired: bool | None = None) -> dict:
    """Claim "arm a did better than arm b" (per-seed values; `better` "higher" or "lower").
    Effect: mean(a) - mean(b), signed so that > 0 is the claimed way. Paired by seed when
    `paired` (default: when both have the same number of values and pairs are finite)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    sign = 1 if better == "higher" else -1
    paired = (a.size == b.size) if paired is None else paired
    if paired:
        ok = np.isfinite(a) & np.isfinite(b)
        d = a[ok] - b[ok]
        n = int(d.size)
        if n < 2 or d.std() == 0:
            return _result(sign * (d.mean() if n else float("nan")), float("nan"), float("nan"), n, sign, "paired", "")
        se = d.std(ddof=1) / math.sqrt(n)
        p = 2 * stats.t.sf(abs(d.mean() / se), n - 1)
        return _result(sign * d.mean(), stats.t.ppf(0.975, n - 1) * se, p, n, sign, "paired", "")
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    return (
        from_stats(a.mean(), a.std(ddof=1), a.size, b.mean(), b.std(ddof=1), b.size, better)
        if a.size > 1 and b.size > 1
        else _result(float("nan"), float("nan"), float("nan"), min(a.size, b.size), sign, "welch", "")
    )


def from_stats(
    mean_a: float, sd_a: float, n_a: int, mean_b: float, sd_b: float, n_b: int, better: str = "higher"
) -> dict:
    """`arms` from published summaries (mean, sample sd with ddof 1, n per arm): Welch's test
    and the Welch–Satterthwaite CI of the difference."""
    sign = 1 if better == "higher" else -1
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    se = math.sqrt(va + vb)
    if not se > 0:
        return _result(sign * (mean_a - mean_b), float("nan"), float("nan"), min(n_a, n_b), sign, "welch", "")
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    diff = mean_a - mean_b
    p = 2 * stats.t.sf(abs(diff / se), df)
    return _result(sign * diff, stats.t.ppf(0.975, df) * se, p, min(n_a, n_b), sign, "welch", "")


def best(arm: Sequence[float], alternatives: dict[str, Sequence[float]], better: str = "higher") -> dict:
    """Claim "`arm` is the best" against named `alternatives` (per-seed values each): the
    comparison that decides it (the weakest win, or the strongest loss) with "against" naming
    it and "comparisons" holding every one. The claim's p: the largest p when every effect is
    in the claimed direction (intersection-union), else the smallest p of a loss times the
    number of alternatives (capped at 1)."""
    comparisons = {name: {**arms(arm, other, better), "against": name} for name, other in alternatives.items()}
    results = list(comparisons.values())
    if not results:
        raise ValueError("best: no alternatives")
    losses = [r for r in results if not r["effect"] > 0]
    if losses:  # a NaN effect is no win either
        decisive = min(losses, key=lambda r: r["p"] if np.isfinite(r["p"]) else np.inf)
        p = min(1.0, decisive["p"] * len(results)) if np.isfinite(decisive["p"]) else float("nan")
    else:
        decisive = max(results, key=lambda r: r["p"] if np.isfinite(r["p"]) else np.inf)
        p = decisive["p"]
    return {**decisive, "p": float(p), "test": "best", "comparisons": comparisons}


def spread(values_a: np.ndarray, values_b: np.ndarray, smaller: str = "b") -> dict:
    """Claim "the settings differ less in condition `smaller`": values_a, values_b [K, S]
    (K settings, S seeds, the same seeds in both). Per seed, the sample sd over the K settings;
    effect: sd(a) - sd(b) (for smaller = "b"), paired by seed."""
    sd = lambda v: np.nanstd(np.asarray(v, float), axis=0, ddof=1)
    a, b = sd(values_a), sd(values_b)
    r = arms(a, b, "higher") if smaller == "b" else arms(b, a, "higher")
    return {**r, "test": "spread", "spread_a": a.tolist(), "spread_b": b.tolist()}


def logrank(
    times_a: Sequence[float],
    reached_a: Sequence[float],
    times_b: Sequence[float],
    reached_b: Sequence[float],
    better: str = "lower",
) -> dict:
    """Claim "arm a reaches the threshold sooner (`better` "lower") than arm b", on censored
    times: per seed, the time it reached the threshold, or, where it never did (`reached` 0),
    the time it was last seen (its run's end). The log-rank test (Mantel-Haenszel, two-sided);
    effect: the log hazard ratio of reaching, a against b, (O_a - E_a) / V (Peto's estimate),
    with its 95% CI +-1.96 / sqrt(V), signed so that > 0 is the claimed way."""
    ta, tb = np.asarray(times_a, float), np.asarray(times_b, float)
    ea, eb = np.asarray(reached_a, float) > 0, np.asarray(reached_b, float) > 0
    sign = 1 if better == "lower" else -1
    times = np.concatenate([ta, tb])
    events = np.concatenate([ea, eb])
    in_a = np.concatenate([np.ones(ta.size, bool), np.zeros(tb.size, bool)])
    observed = expected = variance = 0.0
    for t in np.unique(times[events]):
        at_risk = times >= t
        n, n_a = int(at_risk.sum()), int((at_risk & in_a).sum())
        d, d_a = int((events & (times == t)).sum()), int((events & (times == t) & in_a).sum())
        observed += d_a
        expected += d * n_a / n
        variance += d * (n_a / n) * (1 - n_a / n) * (n - d) / (n - 1) if n > 1 else 0.0
    n_seeds = int(min(ta.size, tb.size))
    if not variance > 0:
        return _result(float("nan"), float("nan"), float("nan"), n_seeds, sign, "log-rank", "log hazard ratio")
    log_hr = (observed - expected) / variance
    p = float(stats.chi2.sf((observed - expected) ** 2 / variance, 1))
    return _result(sign * log_hr, 1.959964 / math.sqrt(variance), p, n_seeds, sign, "log-rank", "log hazard ratio")


TESTS = {"trend": trend, "arms": arms, "best": best, "spread": spread, "logrank": logrank}


def _plain(v):
    """Inputs as JSON values: arrays to (nested) lists, NaN kept as a float."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (np.ndarray, list, tuple)):
        return np.asarray(v, float).tolist()
    return v


def tested(kind: str, **inputs) -> dict:
    """The claim test `kind` (one of TESTS) run on `inputs` (its per-seed data), the record
    keeping them as "inputs" beside "kind" (undecided until `decide`)."""
    if kind not in TESTS:
        raise ValueError(f"kind must be one of {sorted(TESTS)}, not {kind!r}")
    inputs = {k: _plain(v) for k, v in inputs.items()}
    return {**TESTS[kind](**inputs), "kind": kind, "inputs": inputs}


def recompute(records: list[dict]) -> list[dict]:
    """Every record's test rerun from its stored inputs, all decided together (Holm): what a
    published set of verdicts must equal."""
    rerun = lambda r: {
        k: v for k, v in TESTS[r["kind"]](**r["inputs"]).items() if k != "unit"
    }  # the caller's unit stays
    return decide([{**r, **rerun(r)} for r in records])


def save(path: str, decided: list[dict], sources: dict[str, dict], family_size: int | None = None) -> None:
    """Decided claims, each with the inputs of its test (the per-seed data), and the provenance
    of every study they came from ({study: {"dir", "provenance"}}), as one JSON file (docs/data/);
    `family_size` as given to `decide`."""
    import json
    import os

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    clean = lambda x: (
        {k: clean(v) for k, v in x.items()}
        if isinstance(x, dict)
        else [clean(v) for v in x]
        if isinstance(x, (list, tuple))
        else float(x)
        if isinstance(x, np.floating)
        else int(x)
        if isinstance(x, np.integer)
        else x
    )
    with open(path, "w") as f:
        json.dump(
            clean(
                {
                    "rule": "Holm over every claim in this file"
                    + (f" and the family's others, not run (p = 1): {family_size} in all" if family_size else "")
                    + "; agrees / disagrees at adjusted p < 0.05",
                    **({"family_size": family_size} if family_size else {}),
                    "sources": sources,
                    "claims": decided,
                }
            ),
            f,
            indent=1,
        )
        f.write("\n")


def holm(ps: Sequence[float], family_size: int | None = None) -> list[float]:
    """Holm's step-down adjusted p-values (NaN stays NaN and does not count as a test). With
    `family_size`, the family's claims not among `ps` (not run) count as tests with p = 1, so
    an adjusted p does not depend on how much of the family has run (conservative)."""
    ps = np.asarray(ps, float)
    out = np.full(ps.shape, np.nan)
    idx = [i for i in np.argsort(ps) if np.isfinite(ps[i])]
    m, running = max(len(idx), family_size or 0), 0.0
    for k, i in enumerate(idx):
        running = max(running, min(1.0, (m - k) * ps[i]))
        out[i] = running
    return out.tolist()


def decide(results: list[dict], family_size: int | None = None) -> list[dict]:
    """Each claim's verdict from its Holm-adjusted p over `results` (the claims of one report;
    `family_size`: its registered size, see `holm`)."""
    adjusted = holm([r["p"] for r in results], family_size)
    out = []
    for r, q in zip(results, adjusted):
        if not np.isfinite(q) or q >= ALPHA:
            v = "inconclusive"
        else:
            v = "agrees" if r["effect"] > 0 else "disagrees"
        out.append({**r, "p_holm": q, "verdict": v})
    return out


def table(decided: list[dict]) -> list[str]:
    """A markdown claims table: study, claim, verdict, effect (95% CI), n, p, Holm p; one row
    per claim (tests/test_claims_registry.py checks each against the data)."""
    cell = lambda text: text.replace("|", "\\|")  # a "|" would end the cell
    lines = ["| study | claim | verdict | effect (95% CI) | n | p | Holm p |", "|---|---|---|---|---|---|---|"]
    for c in decided:
        unit = cell(f" {c['unit']}") if c.get("unit") else ""
        lines.append(
            f"| {c['study']} | {cell(c['claim'])} | **{c['verdict']}** | {num(c['effect'])} "
            f"({num(c['ci'][0])} to {num(c['ci'][1])}){unit} | {c['n']} | {num(c['p'])} | {num(c['p_holm'])} |"
        )
    return lines


def num(v: float) -> str:
    """A claim's number as the reports print it: 3 significant digits, "–" when undefined."""
    return f"{v:.3g}" if np.isfinite(v) else "–"


def describe(r: dict) -> str:
    """One line: verdict, effect with its 95% CI, the test, n, p and the adjusted p."""
    unit = f" {r['unit']}" if r.get("unit") else ""
    test = {
        "trend": "slope over the grid, seeds as blocks",
        "paired": "paired t-test by seed",
        "welch": "Welch's t-test",
        "spread": "per-seed sd over the settings, paired t-test by seed",
        "best": f"against each alternative, paired by seed; decided by {r.get('against')}",
        "log-rank": "log-rank test on censored times (a seed that never reached it: censored at its run's end)",
    }[r["test"]]
    return (
        f"**{r['verdict']}**: effect {num(r['effect'])}{unit} in the claimed direction "
        f"(95% CI {num(r['ci'][0])} to {num(r['ci'][1])}; {test}, n = {r['n']} seeds; "
        f"p = {num(r['p'])}, Holm-adjusted {num(r['p_holm'])})"
    )

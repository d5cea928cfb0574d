"""Claims tested as they are stated (experiments.claims): synthetic data with known answers,
hand-computed Holm, pairing by seed, and report 1's reach ε case from its published table."""

import math

import numpy as np
import pytest
from scipy import stats

from experiments import claims

GRID = [0.8, 0.9, 0.95, 0.99, 0.995]  # unevenly spaced: the trend is per grid step (rank)


def _curves(slope: float, seed: int = 0, noise: float = 0.3) -> np.ndarray:
    """Final returns [P, S]: a seed effect, `slope` per grid step, and noise."""
    rng = np.random.default_rng(seed)
    P, S = len(GRID), 5
    return rng.normal(0, 2.0, S)[None] + slope * np.arange(P)[:, None] + rng.normal(0, noise, (P, S))


def test_a_true_monotone_effect_agrees_and_its_reverse_disagrees():
    up = claims.trend(GRID, _curves(1.0), "higher")
    assert up["p"] < 1e-6 and up["ci"][0] < 1.0 < up["ci"][1]  # the slope's CI covers the true 1 per step
    assert claims.decide([up])[0]["verdict"] == "agrees"
    assert claims.decide([claims.trend(GRID, _curves(-1.0), "higher")])[0]["verdict"] == "disagrees"
    assert claims.decide([claims.trend(GRID, _curves(-1.0), "lower")])[0]["verdict"] == "agrees"


def test_no_effect_is_inconclusive():
    nulls = [claims.trend(GRID, _curves(0.0, seed=s), "higher") for s in range(20)]
    verdicts = [r["verdict"] for r in claims.decide(nulls)]
    assert verdicts.count("inconclusive") == 20  # Holm over 20 null claims: none passes
    assert claims.decide([claims.trend(GRID, np.ones((5, 1)), "higher")])[0]["verdict"] == "inconclusive"  # n = 1


def test_the_trend_removes_seed_effects_and_a_diverged_seed():
    y = _curves(0.2, noise=0.05)  # a small effect under large seed-to-seed offsets (sd 2)
    assert claims.trend(GRID, y, "higher")["p"] < 1e-3
    y[2, 1] = np.nan  # a diverged seed drops out of every point
    assert claims.trend(GRID, y, "higher")["n"] == 4


def test_pairing_by_seed_sees_what_welch_misses():
    rng = np.random.default_rng(1)
    seed_effect = rng.normal(0, 3.0, 6)
    a, b = seed_effect + 0.5 + rng.normal(0, 0.1, 6), seed_effect + rng.normal(0, 0.1, 6)
    paired, welch = claims.arms(a, b), claims.arms(a, b, paired=False)
    assert paired["test"] == "paired" and paired["p"] < 1e-3 and welch["p"] > 0.5
    assert paired["effect"] == pytest.approx(np.mean(a - b))
    assert claims.arms(b, a, better="lower")["effect"] == pytest.approx(np.mean(a - b))  # "lower is better" flips it


def test_holm_by_hand():
    assert claims.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    adjusted = claims.holm([0.2, float("nan"), 0.001])
    assert adjusted[0] == pytest.approx(0.2) and math.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.002)
    decided = claims.decide([{"p": 0.01, "effect": 1.0}, {"p": 0.04, "effect": 1.0}, {"p": 0.03, "effect": -1.0}])
    assert [d["verdict"] for d in decided] == ["agrees", "inconclusive", "inconclusive"]  # 0.04 alone would pass


def test_report_1_reach_clip_ratio_case_agrees_when_tested_as_claimed():
    """docs/results.md's reach ε table (5 seeds, population sd): ε 0.1 -0.4486 ± 0.14, ε 0.3 -1.036 ±
    0.17. The old report tested "middle best against the ends" (p = 0.96, "disagrees"); the claim
    "low ε helped" is the lowest against the highest ε: p ≈ 0.001, effect +0.59 [0.33, 0.84]."""
    to_sample = math.sqrt(5 / 4)  # ddof 0 -> ddof 1
    r = claims.from_stats(-0.4486, 0.14 * to_sample, 5, -1.036, 0.17 * to_sample, 5, "higher")
    assert 5e-4 < r["p"] < 1.5e-3 and r["effect"] == pytest.approx(0.5874)
    assert r["ci"][0] == pytest.approx(0.33, abs=0.01) and r["ci"][1] == pytest.approx(0.84, abs=0.01)
    # even among report 1's six reach claims (Holm x 6) it agrees
    others = [{"p": 0.5, "effect": 1.0}] * 5
    assert claims.decide([r] + others)[0]["verdict"] == "agrees"
    assert "**agrees**" in claims.describe(claims.decide([r])[0])


def _seeds(mean: float, seed: int, n: int = 6, sd: float = 0.3) -> np.ndarray:
    return mean + np.random.default_rng(seed).normal(0, sd, n)


def test_best_needs_a_win_over_every_alternative_and_one_loss_refutes_it():
    """ "red is best": red beats both alternatives -> agrees, its p the larger of the two; red
    ties one -> inconclusive, decided by that one; one alternative beats red -> disagrees,
    with Bonferroni over the two."""
    red = _seeds(10.0, 0)
    wins = claims.best(red, {"a": _seeds(8.0, 1), "b": _seeds(9.0, 2)})
    assert wins["against"] == "b" and wins["p"] == max(c["p"] for c in wins["comparisons"].values())
    assert claims.decide([wins])[0]["verdict"] == "agrees"
    tie = claims.best(red, {"a": _seeds(8.0, 1), "b": red + np.random.default_rng(3).normal(0, 0.3, 6)})
    assert tie["against"] == "b" and claims.decide([tie])[0]["verdict"] == "inconclusive"
    loss = claims.best(red, {"a": _seeds(8.0, 1), "b": _seeds(12.0, 4)})
    assert loss["against"] == "b" and loss["effect"] < 0
    assert loss["p"] == pytest.approx(2 * loss["comparisons"]["b"]["p"])
    assert claims.decide([loss])[0]["verdict"] == "disagrees"


def test_spread_compares_the_settings_sd_seed_by_seed():
    """Six settings whose means differ by 1 each in condition a, and all alike in b: the
    per-seed sd of a is sd(0..5) = 1.87 and of b about 0.1, so the claim "b differs less" agrees
    with an effect near 1.77; swapping the conditions disagrees."""
    rng = np.random.default_rng(0)
    a = np.arange(6.0)[:, None] + rng.normal(0, 0.1, (6, 5))
    b = 3.0 + rng.normal(0, 0.1, (6, 5))
    r = claims.spread(a, b)
    assert r["ci"][0] < np.std(np.arange(6.0), ddof=1) - 0.1 < r["ci"][1] + 0.1 and r["effect"] > 1.5
    assert claims.decide([r])[0]["verdict"] == "agrees"
    assert claims.decide([claims.spread(b, a)])[0]["verdict"] == "disagrees"


def test_logrank_by_hand_and_with_censoring():
    """a reaches at t = 1, 2; b at 3 and never by its end at 4 (censored). By hand: at t = 1,
    4 at risk (2 of a), E_a = 1/2, V = 1/4; at t = 2, 3 at risk (1 of a), E_a = 1/3, V = 2/9;
    at t = 3 none of a at risk. O_a - E_a = 7/6, V = 17/36: log HR = 42/17, chi2 = (7/6)^2 / V."""
    r = claims.logrank([1, 2], [1, 1], [3, 4], [1, 0], better="lower")
    assert r["effect"] == pytest.approx(42 / 17)
    assert r["p"] == pytest.approx(stats.chi2.sf((7 / 6) ** 2 / (17 / 36), 1))
    assert r["ci"] == pytest.approx([42 / 17 - 1.959964 / math.sqrt(17 / 36), 42 / 17 + 1.959964 / math.sqrt(17 / 36)])
    assert claims.logrank([1, 2], [1, 1], [3, 4], [1, 0], better="higher")["effect"] == pytest.approx(-42 / 17)
    # a censored time is not an event: b's 1.5 censored (left the race unseen) against reached at 1.5
    censored, reached = (
        claims.logrank([1, 2], [1, 1], [1.5, 3], [0, 1]),
        claims.logrank([1, 2], [1, 1], [1.5, 3], [1, 1]),
    )
    assert censored["effect"] > reached["effect"] and censored["p"] != pytest.approx(reached["p"])
    nothing = claims.logrank([5, 5], [0, 0], [5, 5], [0, 0])  # nobody reached it: undefined, not a verdict
    assert np.isnan(nothing["p"]) and claims.decide([nothing])[0]["verdict"] == "inconclusive"

import numpy as np
import pytest
from scipy import stats as scipy_stats

from experiments import claims, stats


def test_ci95_uses_the_t_distribution():
    c = stats.ci95([1.0, 2.0, 3.0])
    assert c["mean"] == 2.0 and c["n"] == 3
    assert c["ci"] == pytest.approx(4.302653 * 1.0 / np.sqrt(3), rel=1e-5)  # t_{0.975, 2} = 4.3027
    assert np.isnan(stats.ci95([5.0])["ci"]) and stats.ci95([np.nan, 1.0])["n"] == 1


def test_welch_matches_the_hand_computed_statistic():
    """a = 1..3, b = 4..7: variances 1 and 5/3, so se^2 = 1/3 + 5/12 = 3/4,
    t = -3.5 / sqrt(3/4), and Welch-Satterthwaite df = (3/4)^2 / ((1/3)^2/2 + (5/12)^2/3)."""
    t = -3.5 / np.sqrt(0.75)
    df = 0.75**2 / ((1 / 3) ** 2 / 2 + (5 / 12) ** 2 / 3)
    welch = claims.arms([1, 2, 3], [4, 5, 6, 7], paired=False)
    assert welch["test"] == "welch" and welch["effect"] == pytest.approx(-3.5)
    assert welch["p"] == pytest.approx(2 * scipy_stats.t.sf(abs(t), df), rel=1e-9)
    assert welch["ci"][1] - welch["effect"] == pytest.approx(scipy_stats.t.ppf(0.975, df) * np.sqrt(0.75), rel=1e-9)
    assert claims.arms([1, 2, 3, np.nan], [4, 5, 6, 7], paired=False)["p"] == welch["p"]  # NaN seeds dropped
    assert np.isnan(claims.arms([1.0], [2.0, 3.0])["p"]) and np.isnan(claims.arms([1, 1], [2, 2], paired=False)["p"])

import numpy as np
import pytest
from scipy import stats as scipy_stats

from experiments import stats


def test_ci95_uses_the_t_distribution():
    c = stats.ci95([1.0, 2.0, 3.0])
    assert c["mean"] == 2.0 and c["n"] == 3
    assert c["ci"] == pytest.approx(4.302653 * 1.0 / np.sqrt(3), rel=1e-5)  # t_{0.975, 2} = 4.3027
    assert np.isnan(stats.ci95([5.0])["ci"]) and stats.ci95([np.nan, 1.0])["n"] == 1


def test_welch_p_matches_the_hand_computed_statistic():
    """a = 1..3, b = 4..7: variances 1 and 5/3, so se^2 = 1/3 + 5/12 = 3/4,
    t = -3.5 / sqrt(3/4), and Welch-Satterthwaite df = (3/4)^2 / ((1/3)^2/2 + (5/12)^2/3)."""
    t = -3.5 / np.sqrt(0.75)
    df = 0.75**2 / ((1 / 3) ** 2 / 2 + (5 / 12) ** 2 / 3)
    assert stats.welch_p([1, 2, 3], [4, 5, 6, 7]) == pytest.approx(2 * scipy_stats.t.sf(abs(t), df), rel=1e-9)
    assert stats.welch_p([1, 2, 3, np.nan], [4, 5, 6, 7]) == stats.welch_p([1, 2, 3], [4, 5, 6, 7])  # NaN seeds dropped
    assert np.isnan(stats.welch_p([1.0], [2.0, 3.0])) and np.isnan(stats.welch_p([1, 1], [2, 2]))

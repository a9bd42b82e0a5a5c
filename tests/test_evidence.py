"""Equivalence, pooled tests and power against known values: the references were computed with SciPy 1.17.1
(``mannwhitneyu(method="asymptotic", use_continuity=False)``, ``fisher_exact``) and statsmodels 0.15.0
(``StratifiedTable.oddsratio_pooled`` and ``test_null_odds(correction=True)``)."""

import math

import numpy as np
import pytest

from acteach.evidence import (Equivalence, cochran_mantel_haenszel, fisher_power, narrowest_rate_margin,
                              performance_profile, probability_of_improvement, rank_test_power, rate_equivalence,
                              rate_equivalence_power, shift_equivalence, shift_equivalence_power, shift_for_power,
                              van_elteren)
from acteach.stats import fisher_exact, hodges_lehmann, mann_whitney

OURS = [200.0, 200.0, 199.4, 195.3, 188.6, 141.5, 200.0, 197.9]
THEIRS = [199.8, 200.0, 198.7, 196.4, 199.9]


def test_equivalence_needs_the_whole_interval_strictly_inside_the_margin():
    assert Equivalence(0.0, -0.9, 0.9, 1.0).shown
    assert not Equivalence(0.0, -1.0, 0.5, 1.0).shown
    assert not Equivalence(0.0, -0.5, 1.5, 1.0).shown


def test_shift_equivalence_is_the_hodges_lehmann_interval_at_twice_the_level():
    equivalence = shift_equivalence(OURS, THEIRS, margin=10.0)
    assert (equivalence.estimate, equivalence.low, equivalence.high) == hodges_lehmann(OURS, THEIRS, 0.90)
    assert (round(equivalence.low, 6), round(equivalence.high, 6)) == (-10.1, 0.7)  # 8 runs against 5: wide
    assert not equivalence.shown and shift_equivalence(OURS, THEIRS, margin=10.2).shown
    assert not shift_equivalence([value - 20 for value in OURS], THEIRS, margin=10.2).shown


def test_rate_equivalence_and_the_narrowest_margin_five_runs_allow():
    assert rate_equivalence(27, 30, 5, 5, 0.2).shown is False  # the 90% interval is [-0.23, +0.26]
    assert rate_equivalence(270, 300, 45, 50, 0.2).shown
    narrowest = narrowest_rate_margin(30, 5)
    assert 0.2 < narrowest < 0.3
    assert not any(rate_equivalence(a, 30, b, 5, narrowest * 0.999).shown for a in range(31) for b in range(6))
    assert rate_equivalence_power(0.5, 30, 5, 0.2) == 0.0
    assert 0.0 < rate_equivalence_power(0.9, 300, 300, 0.1) <= 1.0


def test_cochran_mantel_haenszel_against_statsmodels():
    assert cochran_mantel_haenszel([(9, 30, 1, 5), (27, 30, 5, 5), (11, 30, 4, 5), (3, 30, 2, 5)]) == pytest.approx(
        (0.3373493975903614, 0.11854399949443173), rel=1e-12)
    assert cochran_mantel_haenszel([(27, 30, 5, 5), (9, 30, 1, 5), (10, 30, 0, 5)]) == pytest.approx(
        (2.3888888888888893, 0.5262096145910367), rel=1e-12)
    # no stratum with both successes and failures: nothing to test
    assert cochran_mantel_haenszel([(5, 5, 3, 3)])[1] == 1.0
    with pytest.raises(ValueError, match="at least two trials"):
        cochran_mantel_haenszel([(1, 1, 0, 0)])


def test_van_elteren_of_one_stratum_is_the_tie_corrected_rank_test():
    z, p = van_elteren([(OURS, THEIRS)])
    assert p == pytest.approx(0.6033886261190639, rel=1e-12)  # SciPy's asymptotic Mann-Whitney, ties corrected
    assert z < 0  # OURS rank lower
    # two identical strata carry twice the evidence: Z grows by sqrt(2)
    assert van_elteren([(OURS, THEIRS)] * 2)[0] == pytest.approx(z * math.sqrt(2))
    with pytest.raises(ValueError, match="both groups"):
        van_elteren([(OURS, [])])


def test_fisher_power_is_exact():
    assert fisher_power(0.2, 0.8, 30, 5) == pytest.approx(0.7373194220311071, rel=1e-12)  # SciPy's fisher_exact
    # equal rates: the rejection probability is at most the level (the test is conservative)
    assert fisher_power(0.5, 0.5, 30, 5) <= 0.05
    assert fisher_power(0.0, 1.0, 30, 5) == (1.0 if fisher_exact(0, 30, 5, 5) < 0.05 else 0.0)


def test_rank_test_power_holds_its_level_and_grows_with_the_shift():
    assert rank_test_power(0.0, 30, 5) <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / 20_000)
    powers = [rank_test_power(shift, 30, 5) for shift in (0.5, 1.0, 1.5, 2.0)]
    assert powers == sorted(powers) and powers[-1] > 0.9
    assert shift_for_power(30, 5) == 1.5
    assert shift_for_power(30, 30) < 1.0
    assert shift_for_power(2, 5) == math.inf  # two runs against five never reach p < 0.05


def test_shift_equivalence_power_of_identical_codes():
    assert shift_equivalence_power([200.0] * 10, 30, 5, margin=1.0) == 1.0
    assert shift_equivalence_power(np.linspace(0, 200, 30), 30, 5, margin=10.0) == 0.0
    spread = np.random.default_rng(0).normal(190, 5, 30)
    assert shift_equivalence_power(spread, 30, 5, 10.0) > shift_equivalence_power(spread, 30, 5, 5.0)
    assert shift_equivalence_power(spread, 1, 5, 10.0) == 0.0  # one run against five: no interval


def test_the_probability_of_improvement_is_mann_whitneys_u_over_all_pairs():
    generator = np.random.default_rng(3)
    for _ in range(20):
        first, second = generator.integers(0, 6, 30).astype(float), generator.integers(0, 6, 5).astype(float)
        estimate, low, high = probability_of_improvement(first, second, resamples=2000)
        assert estimate == pytest.approx(mann_whitney(first, second)[0] / (30 * 5))
        assert low <= estimate <= high
    assert probability_of_improvement([1.0, 2.0], [1.0, 2.0]) == (0.5, 0.0, 1.0)  # either side may draw [1, 1]
    assert probability_of_improvement([5.0, 6.0], [1.0, 2.0]) == (1.0, 1.0, 1.0)


def test_its_interval_resamples_both_groups():
    # a single value on one side: only the other side's resampling moves the estimate
    spread = probability_of_improvement([1.0, 2.0, 3.0, 4.0], [2.5], resamples=4000)
    assert spread[0] == 0.5 and spread[1] < 0.5 < spread[2]
    fixed = probability_of_improvement([3.0], [1.0, 2.0, 4.0, 5.0], resamples=4000)
    assert fixed[0] == 0.5 and fixed[1] < 0.5 < fixed[2]


def test_a_performance_profile_is_the_share_above_each_threshold_with_a_band():
    values = np.array([10.0, 50.0, 50.0, 120.0, 200.0])
    share, low, high = performance_profile(values, [0.0, 10.0, 50.0, 199.0, 200.0], resamples=3000)
    assert share.tolist() == [1.0, 0.8, 0.4, 0.2, 0.0]
    assert np.all(low <= share) and np.all(share <= high) and np.all(np.diff(share) <= 0)
    assert (low[0], high[0], low[-1], high[-1]) == (1.0, 1.0, 0.0, 0.0)

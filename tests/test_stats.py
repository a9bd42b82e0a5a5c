"""The statistics against known values: the reference numbers were computed with SciPy 1.17.1
(``fisher_exact``, ``mannwhitneyu(method="exact")``, ``permutation_test`` of the rank sum with every split) and
statsmodels 0.15.0 (``confint_proportions_2indep(method="newcomb")``, ``multipletests(method="holm")``)."""

import itertools
import math

import numpy as np
import pytest

from acteach.stats import (bootstrap_interval, fisher_exact, hodges_lehmann, holm,
                           interquartile_mean, lower_tail_size, mann_whitney, midranks, newcombe_interval,
                           u_distribution, wilson_interval)

SEEDS_30 = [0.346, 0.822, 0.33, -1.303, 0.905, 0.446, -0.537, 0.581, 0.365, 0.294, 0.028, 0.547, -0.736, -0.163,
            -0.482, 0.599, 0.04, -0.292, -0.782, -0.257, 0.008, -0.276, 1.294, 1.007, -2.711, -1.889, -0.175,
            -0.422, 0.214, 0.217]
RUNS_5 = [2.918, -0.312, 0.422, 2.843, 1.447]


def test_interquartile_mean():
    assert interquartile_mean(np.array([1.0, 2.0, 3.0, 4.0, 100.0])) == pytest.approx(3.0)
    assert interquartile_mean(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(2.5)
    rows = np.array([[1.0, 2.0, 3.0, 4.0, 100.0], [0.0, 0.0, 1.0, 1.0, 1.0]])
    assert interquartile_mean(rows).tolist() == pytest.approx([3.0, 2 / 3])


def test_wilson_interval_known_values():
    low, high = wilson_interval(4, 5)
    assert (round(low, 3), round(high, 3)) == (0.376, 0.964)
    assert wilson_interval(0, 5)[0] == pytest.approx(0.0, abs=1e-12)
    assert wilson_interval(5, 5)[1] == pytest.approx(1.0)


def test_bootstrap_is_seeded_and_brackets_the_statistic():
    values = np.array([9.3, 137.5, 184.9, 187.4, 188.7])
    first = bootstrap_interval(values, interquartile_mean, seed=0)
    assert first == bootstrap_interval(values, interquartile_mean, seed=0)
    estimate, low, high = first
    assert low <= estimate <= high
    assert estimate == pytest.approx((137.5 + 184.9 + 187.4) / 3)
    mean, low, high = bootstrap_interval(values, np.mean)
    assert low <= mean <= high


def test_bootstrap_applies_any_reducer_to_each_resample():
    median, low, high = bootstrap_interval(np.arange(30.0), np.median)
    assert median == 14.5 and low < median < high
    assert interquartile_mean(np.array([[1.0, 5.0], [2.0, 6.0], [3.0, 7.0], [100.0, 8.0]]), axis=0).tolist() == [
        2.5, 6.5]


def test_bootstrap_interval_is_unchanged_by_the_move_to_stats():
    """The numbers the notebooks print: the same generator draws as before."""
    values = np.array([9.3, 137.5, 184.9, 187.4, 188.7])
    assert bootstrap_interval(values, interquartile_mean) == pytest.approx(
        (169.9333333333333, 52.03333333333333, 188.26666666666665), rel=1e-15)
    assert bootstrap_interval(values, np.mean) == pytest.approx((141.56, 70.82, 187.42), rel=1e-15)


@pytest.mark.parametrize("counts, expected", [
    ((1, 5, 20, 30), 0.1336035880627911),
    ((0, 5, 10, 30), 0.2915054584883807),
    ((4, 30, 4, 5), 0.00599447990339831),
    ((1, 5, 6, 10), 0.28205128205128205),
    ((12, 30, 1, 5), 0.6299810246679316),
    ((5, 5, 30, 30), 1.0),
    ((3, 5, 17, 30), 1.0),
])
def test_fisher_exact_against_scipy(counts, expected):
    assert fisher_exact(*counts) == pytest.approx(expected, rel=1e-12)
    a, n_a, b, n_b = counts
    assert fisher_exact(b, n_b, a, n_a) == pytest.approx(expected, rel=1e-12)  # the groups' order is irrelevant


def test_fisher_exact_rejects_impossible_counts():
    with pytest.raises(ValueError, match="cannot exceed"):
        fisher_exact(6, 5, 1, 5)
    with pytest.raises(ValueError, match="successes_b must be a non-negative integer"):
        fisher_exact(1, 5, 1.5, 5)


def test_mann_whitney_without_ties_against_scipy():
    assert mann_whitney([1.2, 3.4, 5.5, 2.2, 9.9, 7.1, 0.3], [4.4, 8.8, 6.6, 10.1, 11.2]) == pytest.approx(
        (6.0, 0.07323232323232323), rel=1e-12)
    assert mann_whitney(SEEDS_30, RUNS_5) == pytest.approx((30.0, 0.03281253850513813), rel=1e-12)


def test_mann_whitney_with_ties_against_scipy_permutation_test():
    first, second = [3, 5, 5, 7, 9, 12, 12, 31, 31, 31, 31, 31], [2, 3, 5, 5, 7]
    assert mann_whitney(first, second) == pytest.approx((52.0, 0.02068519715578539), rel=1e-12)
    assert mann_whitney(second, first)[1] == pytest.approx(0.02068519715578539, rel=1e-12)
    assert mann_whitney([1, 1, 2, 2, 2, 3, 40, 40, 40, 40], [40, 40, 40, 3, 2]) == pytest.approx(
        (17.0, 0.41025641025641024), rel=1e-12)


def test_mann_whitney_counts_every_split():
    """Against enumerating all C(9, 4) splits by hand, with ties and an infinite value (a run never solved)."""
    first, second = [4.0, 4.0, 7.0, math.inf, 1.0], [4.0, math.inf, math.inf, 9.0]
    pooled = np.array(first + second)
    ranks = np.array([np.sum(pooled < value) + (np.sum(pooled == value) + 1) / 2 for value in pooled])
    observed = ranks[len(first):].sum()
    sums = [ranks[list(split)].sum() for split in itertools.combinations(range(len(pooled)), len(second))]
    tail = min(np.mean(np.array(sums) <= observed + 1e-9), np.mean(np.array(sums) >= observed - 1e-9))
    u, p = mann_whitney(first, second)
    assert p == pytest.approx(min(1.0, 2 * tail), rel=1e-12)
    wins = sum((a > b) + 0.5 * (a == b) for a in first for b in second)
    assert u == wins


def test_mann_whitney_rejects_empty_and_nan():
    with pytest.raises(ValueError, match="at least one value"):
        mann_whitney([], [1.0])
    with pytest.raises(ValueError, match="NaN"):
        mann_whitney([1.0, math.nan], [1.0])


@pytest.mark.parametrize("counts, expected", [
    ((56, 70, 48, 80), (0.05243147240236498, 0.33387265403690614)),  # Newcombe's (1998) own example
    ((9, 10, 3, 10), (0.1705227239345029, 0.809017973535488)),
    ((5, 5, 30, 30), (-0.43448246478317476, 0.11351339317396891)),
    ((0, 5, 10, 30), (-0.5121994835545616, 0.12346422402874385)),
    ((10, 10, 0, 20), (0.6790860371419145, 1.0)),
])
def test_newcombe_interval_against_statsmodels(counts, expected):
    difference, low, high = newcombe_interval(*counts)
    assert difference == pytest.approx(counts[0] / counts[1] - counts[2] / counts[3])
    assert (low, high) == pytest.approx(expected, rel=1e-9)


def test_rates_need_trials_and_holm_needs_p_values():
    with pytest.raises(ValueError, match="at least one trial"):
        newcombe_interval(0, 0, 1, 5)
    with pytest.raises(ValueError, match="0 <= successes <= trials, got 6 of 5"):
        wilson_interval(6, 5)
    with pytest.raises(ValueError, match=r"p-values must lie in \[0, 1\]"):
        holm([0.01, math.nan, 0.02])


def test_u_distribution_counts_every_split():
    # n = 3, m = 4: the 35 splits by U, as tabulated by Mann and Whitney (1947)
    assert (u_distribution(3, 4) * 35).round().tolist() == [1, 1, 2, 3, 4, 4, 5, 4, 4, 3, 2, 1, 1]
    assert u_distribution(30, 5).sum() == pytest.approx(1.0) and len(u_distribution(5, 30)) == 151
    assert lower_tail_size(3, 4, 2 / 35) == 2 and lower_tail_size(3, 4, 1.9 / 35) == 1
    assert midranks([3.0, 1.0, 3.0, 2.0]).tolist() == [3.5, 1.0, 3.5, 2.0]


def test_hodges_lehmann_interval_is_the_set_the_exact_test_accepts():
    first, second = np.array(SEEDS_30), np.array(RUNS_5)
    shift, low, high = hodges_lehmann(first, second)
    assert shift == np.median(np.subtract.outer(first, second))
    for edge, inside in ((low, +1), (high, -1)):
        assert mann_whitney(first - (edge + inside * 1e-9), second)[1] >= 0.05
        assert mann_whitney(first - (edge - inside * 1e-9), second)[1] < 0.05
    assert hodges_lehmann([1.0, 2.0], [3.0, 4.0]) == (-2.0, -math.inf, math.inf)  # too few runs to reject


def test_holm_against_statsmodels():
    assert holm([0.01, 0.04, 0.03, 0.005, 0.5]) == pytest.approx([0.04, 0.09, 0.09, 0.025, 0.5])
    assert holm([0.5, 0.9]) == [1.0, 1.0]
    assert holm([]) == []



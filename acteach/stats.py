"""Statistics for comparing runs: intervals for what a set of runs shows, and exact tests
for whether two sets differ.

Everything is computed from first principles (integer counts where a test is exact,
a seeded generator where it resamples), so a report gives the same numbers on every
machine and every run.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np


def interquartile_mean(values: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Mean of the values left after dropping the lowest and highest quarter (rounded
    down), along ``axis``."""
    ordered = np.sort(np.moveaxis(np.asarray(values, dtype=float), axis, -1), axis=-1)
    cut = ordered.shape[-1] // 4
    kept = ordered[..., cut:ordered.shape[-1] - cut]
    return kept.mean(axis=-1) if kept.ndim > 1 else float(kept.mean())


def bootstrap_interval(values: np.ndarray, statistic, confidence: float = 0.95,
                       resamples: int = 10_000,
                       seed: int = 0) -> tuple[float, float, float]:
    """The statistic, and a percentile-bootstrap interval from ``resamples`` resamples
    drawn with ``seed``.

    ``statistic`` reduces an array along the axis it is given as ``axis``, as
    :func:`interquartile_mean`, ``np.mean`` and ``np.median`` do.
    """
    values = np.asarray(values, dtype=float)
    draws = resamples_of(values, resamples, np.random.default_rng(seed))
    low, high = percentile_bounds(statistic(draws, axis=-1), confidence)
    return float(statistic(values)), float(low), float(high)


def resamples_of(values: np.ndarray, count: int,
                 generator: np.random.Generator) -> np.ndarray:
    """``count`` draws of ``len(values)`` values with replacement, one per row."""
    if len(values) == 0:
        raise ValueError("cannot resample an empty set of values")
    return values[generator.integers(0, len(values), size=(count, len(values)))]


def percentile_bounds(resampled: np.ndarray, confidence: float) -> np.ndarray:
    """The two percentiles that cut ``(1 - confidence) / 2`` off each tail of the
    resampled statistics (along the first axis)."""
    tail = (1.0 - confidence) / 2.0
    return np.quantile(resampled, [tail, 1.0 - tail], axis=0)


def wilson_interval(successes: int, trials: int,
                    confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"a rate needs at least one trial and 0 <= successes <= trials, "
                         f"got {successes} of {trials}")
    z = _normal_quantile(0.5 + confidence / 2.0)
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = (z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
            / (1 + z * z / trials))
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe_interval(successes_a: int, trials_a: int, successes_b: int, trials_b: int,
                      confidence: float = 0.95) -> tuple[float, float, float]:
    """The difference of two proportions, a/n_a - b/n_b, and Newcombe's hybrid score
    interval for it (his method 10, 1998): each proportion's Wilson interval, combined
    as if the two were independent normal errors.

    Unlike the textbook interval it stays inside [-1, 1] and does not shrink to a point
    at 0/n or n/n.
    """
    low_a, high_a = wilson_interval(successes_a, trials_a, confidence)
    low_b, high_b = wilson_interval(successes_b, trials_b, confidence)
    p_a, p_b = successes_a / trials_a, successes_b / trials_b
    difference = p_a - p_b
    return (difference, difference - math.hypot(p_a - low_a, high_b - p_b),
            difference + math.hypot(high_a - p_a, p_b - low_b))


def fisher_exact(successes_a: int, trials_a: int,
                 successes_b: int, trials_b: int) -> float:
    """Two-sided p-value of Fisher's exact test that two groups share one success
    probability.

    Given both groups' sizes and the total number of successes, the successes of group
    a follow a hypergeometric law under that hypothesis; the p-value is the probability
    of every split at most as likely as the observed one. The probabilities are compared
    as exact integers (numerators over the common C(n_a + n_b, successes)).
    """
    for name, value in (("successes_a", successes_a), ("trials_a", trials_a),
                        ("successes_b", successes_b), ("trials_b", trials_b)):
        if (not isinstance(value, (int, np.integer)) or isinstance(value, bool)
                or value < 0):
            raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    if successes_a > trials_a or successes_b > trials_b:
        raise ValueError("successes cannot exceed trials")
    total = successes_a + successes_b
    weights = [math.comb(trials_a, split) * math.comb(trials_b, total - split)
               for split in range(max(0, total - trials_b), min(total, trials_a) + 1)]
    observed = math.comb(trials_a, successes_a) * math.comb(trials_b, successes_b)
    return sum(weight for weight in weights if weight <= observed) / sum(weights)


def mann_whitney(first: Sequence[float], second: Sequence[float]) -> tuple[float, float]:
    """The Mann-Whitney U of ``first`` (the pairs in which its value is the larger,
    ties counting one half) and the two-sided p-value of the exact permutation test of its
    rank sum.

    Under the hypothesis that both groups come from one distribution every split
    of the pooled values into groups of these sizes is equally likely. Tied values share
    their mean rank; the p-value is twice the smaller tail, the share of all
    C(n + m, m) splits whose rank sum is at most, or at least, the observed one (capped
    at 1).
    The counts are exact (a dynamic programme over rank sums), so ties need no normal
    approximation. ``U / (n m)`` is the probability that a value of ``first`` beats one
    of ``second``.
    """
    first, second = _two_groups(first, second)
    doubled = _doubled_midranks(np.concatenate([first, second]))
    observed_first = int(doubled[:len(first)].sum())
    u = observed_first / 2 - len(first) * (len(first) + 1) / 2
    smaller, observed = (len(first), observed_first) if len(first) <= len(second) else (
        len(second), int(doubled[len(first):].sum()))
    counts = _rank_sum_counts(doubled, smaller)
    # Python integers, so that the division is rounded once, exactly as the fraction
    tail = int(min(counts[:observed + 1].sum(), counts[observed:].sum()))
    return float(u), min(1.0, 2 * tail / math.comb(len(doubled), smaller))


def hodges_lehmann(first: Sequence[float], second: Sequence[float],
                   confidence: float = 0.95) -> tuple[float, float, float]:
    """The Hodges-Lehmann shift of ``first`` against ``second``, the median of the n m
    differences x - y, and the interval of the shifts d that the exact Mann-Whitney test
    of (x - d, y) at level 1 - ``confidence`` does not reject (Bauer 1972; R's
    ``wilcox.test`` with ``conf.int``): the interval that matches the test.

    Shifting ``first`` by d leaves U equal to the number of differences above d, so the
    test accepts d between the c-th smallest and the c-th largest difference, c the
    number of values U takes in the test's lower rejection tail. The tail is the law of U
    without ties; with tied values the interval is the usual approximation. The interval
    is infinite when the groups are too small for the test to reject at all.
    """
    first, second = _two_groups(first, second)
    differences = np.subtract.outer(first, second).ravel()
    low, high = shift_interval(differences, len(first), len(second), confidence)
    return float(np.median(differences)), float(low), float(high)


def shift_interval(differences: np.ndarray, size_a: int, size_b: int,
                   confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The ends of :func:`hodges_lehmann`'s interval from the ``size_a`` x ``size_b``
    differences x - y along the last axis (any leading axes are groups side by side);
    infinite when the test cannot reject."""
    cut = lower_tail_size(size_a, size_b, (1.0 - confidence) / 2.0)
    if cut == 0:
        infinite = np.full(differences.shape[:-1], math.inf)
        return -infinite, infinite
    ordered = np.sort(differences, axis=-1)
    return ordered[..., cut - 1], ordered[..., -cut]


@functools.lru_cache(maxsize=64)
def u_distribution(size_a: int, size_b: int) -> np.ndarray:
    """P(U = 0), ..., P(U = size_a size_b): the law of the Mann-Whitney U of two groups
    of these sizes drawn from one continuous distribution (no ties)."""
    smaller = min(size_a, size_b)
    counts = _rank_sum_counts(np.arange(2, 2 * (size_a + size_b) + 1, 2), smaller)
    # doubled rank sums of the smaller group, from the least, 2 (1 + ... + smaller), by 2
    least = smaller * (smaller + 1)
    counts = np.asarray(counts[least::2][:size_a * size_b + 1], dtype=float)
    counts.flags.writeable = False
    return counts / math.comb(size_a + size_b, smaller)


def lower_tail_size(size_a: int, size_b: int, probability: float) -> int:
    """How many of U's values, from 0 up, have together a probability of at most
    ``probability`` under :func:`u_distribution`: the exact test's one-sided rejection
    region at that level."""
    tail = np.cumsum(u_distribution(size_a, size_b))
    return int(np.count_nonzero(tail <= probability * (1.0 + 1e-9)))


def midranks(values: Sequence[float]) -> np.ndarray:
    """Each value's rank (1-based) among ``values``, tied values sharing the mean of
    their ranks."""
    return _doubled_midranks(np.asarray(values, dtype=float)) / 2.0


def _two_groups(first: Sequence[float],
                second: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if len(first) == 0 or len(second) == 0:
        raise ValueError("both groups need at least one value")
    if np.isnan(first).any() or np.isnan(second).any():
        raise ValueError("values must not be NaN")
    return first, second


def _doubled_midranks(values: np.ndarray) -> np.ndarray:
    """Twice each value's rank (1-based), tied values sharing the mean of their
    ranks: integers."""
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    doubled = np.empty(len(values), dtype=np.int64)
    start = 0
    while start < len(values):
        end = start
        while end + 1 < len(values) and ordered[end + 1] == ordered[start]:
            end += 1
        doubled[order[start:end + 1]] = (start + 1) + (end + 1)
        start = end + 1
    return doubled


def _rank_sum_counts(doubled: np.ndarray, size: int) -> np.ndarray:
    """How many subsets of ``size`` of the items have each (doubled) rank sum, exactly."""
    # no count exceeds C(items, size): 64-bit integers while that fits, Python's beyond
    exact = np.int64 if math.comb(len(doubled), size) < 2**62 else object
    counts = np.zeros((size + 1, int(doubled.sum()) + 1), dtype=exact)
    counts[0, 0] = 1
    for rank in doubled:
        counts[1:, rank:] = counts[1:, rank:] + counts[:-1, :counts.shape[1] - rank]
    return counts[size]


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given.

    Rejecting the hypotheses whose adjusted p-value is below alpha keeps the probability
    of any false rejection in the whole family below alpha, whatever the dependence
    between the tests: the smallest p-value is multiplied by the family's size m,
    the next by m - 1, and so on, each kept at least as large as the one before.
    """
    if any(not 0.0 <= p <= 1.0 for p in p_values):  # NaN fails both comparisons
        raise ValueError(f"p-values must lie in [0, 1], got {list(p_values)}")
    adjusted = [0.0] * len(p_values)
    running = 0.0
    for position, index in enumerate(sorted(range(len(p_values)),
                                            key=lambda i: p_values[i])):
        running = max(running, min(1.0, (len(p_values) - position) * p_values[index]))
        adjusted[index] = running
    return adjusted


def _normal_quantile(probability: float) -> float:
    """Inverse of the standard normal CDF, by bisection on math.erf (exact enough for
    interval widths)."""
    low, high = -10.0, 10.0
    for _ in range(100):
        middle = (low + high) / 2.0
        if 0.5 * (1.0 + math.erf(middle / math.sqrt(2.0))) < probability:
            low = middle
        else:
            high = middle
    return (low + high) / 2.0

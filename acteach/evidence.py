"""How much a comparison of runs can show: equivalence within a margin fixed in advance,
tests pooled over several experiments, the power of each kind of test, and whole
distributions compared (the probability of improvement and performance profiles).

A test that does not reject shows no difference; it does not show agreement. Agreement
is shown by an equivalence test: the difference is declared within ``margin`` at level
``alpha`` when the (1 - 2 alpha) interval of the difference lies inside (-margin, margin),
which is Schuirmann's two one-sided tests (1987) in the form of an interval. Several
equivalence claims that must all hold need no adjustment (each at ``alpha``: the
intersection-union principle, Berger 1982), whereas a family of "differs" claims does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .stats import (fisher_exact, hodges_lehmann, midranks, newcombe_interval,
                    percentile_bounds, resamples_of, shift_interval, u_distribution)

ALPHA = 0.05
"""The level of every test: a family's error rate for "differs" (after Holm's
adjustment), each equivalence test's for "within the margin"."""


@dataclass(frozen=True)
class Equivalence:
    """A difference, its (1 - 2 alpha) interval and the margin it was tested against."""

    estimate: float
    low: float
    high: float
    margin: float

    @property
    def shown(self) -> bool:
        """The interval lies strictly inside (-margin, margin)."""
        return -self.margin < self.low and self.high < self.margin


def shift_equivalence(first: Sequence[float], second: Sequence[float], margin: float,
                      alpha: float = ALPHA) -> Equivalence:
    """Whether ``first`` is ``second`` shifted by less than ``margin``: the
    Hodges-Lehmann shift and the interval of the exact Mann-Whitney test at level
    2 alpha (:func:`acteach.stats.hodges_lehmann`)."""
    return Equivalence(*hodges_lehmann(first, second, 1.0 - 2.0 * alpha), margin)


def rate_equivalence(successes_a: int, trials_a: int, successes_b: int, trials_b: int,
                     margin: float, alpha: float = ALPHA) -> Equivalence:
    """Whether two success rates differ by less than ``margin``: the difference and
    Newcombe's (1 - 2 alpha) interval (:func:`acteach.stats.newcombe_interval`)."""
    return Equivalence(*newcombe_interval(successes_a, trials_a, successes_b, trials_b,
                                          1.0 - 2.0 * alpha), margin)


def narrowest_rate_margin(trials_a: int, trials_b: int, alpha: float = ALPHA) -> float:
    """The smallest margin that some outcome of ``trials_a`` and ``trials_b`` trials
    could show two rates to be within: below it, :func:`rate_equivalence` cannot succeed
    whatever the runs do."""
    return min(max(-equivalence.low, equivalence.high)
               for equivalence in (rate_equivalence(a, trials_a, b, trials_b, 1.0, alpha)
                                   for a in range(trials_a + 1)
                                   for b in range(trials_b + 1)))


def cochran_mantel_haenszel(tables: Sequence[tuple[int, int, int, int]]
                            ) -> tuple[float, float]:
    """The Mantel-Haenszel common odds ratio of success, group a against group b, over
    ``tables`` of (successes_a, trials_a, successes_b, trials_b), one per stratum, and the
    two-sided p-value of the Cochran-Mantel-Haenszel test that every stratum's odds ratio
    is 1 (chi-square with one degree of freedom, with the continuity correction, as R's
    ``mantelhaen.test``).

    Each stratum is compared within itself, so strata with different success rates
    (experiments that are easy or hard) add their evidence without being mixed.
    """
    deviation = variance = above = below = 0.0
    for successes_a, trials_a, successes_b, trials_b in tables:
        total, successes = trials_a + trials_b, successes_a + successes_b
        if total < 2:
            raise ValueError(f"a stratum needs at least two trials, got {total}")
        failures = total - successes
        deviation += successes_a - trials_a * successes / total
        variance += (trials_a * trials_b * successes * failures
                     / (total * total * (total - 1)))
        above += successes_a * (trials_b - successes_b) / total
        below += (trials_a - successes_a) * successes_b / total
    odds_ratio = above / below if below else math.inf if above else math.nan
    if variance == 0.0:
        return odds_ratio, 1.0
    statistic = max(0.0, abs(deviation) - 0.5) ** 2 / variance
    return odds_ratio, math.erfc(math.sqrt(statistic / 2.0))


def van_elteren(strata: Sequence[tuple[Sequence[float], Sequence[float]]]
                ) -> tuple[float, float]:
    """Van Elteren's stratified rank test (1960) that group a's values are no larger or
    smaller than group b's in any stratum: each stratum's Wilcoxon rank sum of group a
    (tied values sharing their mean rank), centred and weighted by 1 / (N + 1), summed;
    the standardised sum Z (positive when group a ranks higher) and its two-sided
    p-value from the normal law.

    The weights make each stratum count by its evidence rather than its size, which is
    the locally most powerful choice when a shift is common to the strata.
    """
    centred = variance = 0.0
    for first, second in strata:
        values = np.concatenate([np.asarray(first, float), np.asarray(second, float)])
        size_a, size_b, total = len(first), len(second), len(first) + len(second)
        if size_a == 0 or size_b == 0 or np.isnan(values).any():
            raise ValueError("each stratum needs values in both groups, none NaN")
        rank_sum = midranks(values)[:size_a].sum()
        _, ties = np.unique(values, return_counts=True)
        weight = 1.0 / (total + 1)
        centred += weight * (rank_sum - size_a * (total + 1) / 2.0)
        variance += weight**2 * size_a * size_b / 12.0 * (
            total + 1 - float((ties**3 - ties).sum()) / (total * (total - 1)))
    if variance == 0.0:
        return 0.0, 1.0
    z = float(centred / math.sqrt(variance))
    return z, math.erfc(abs(z) / math.sqrt(2.0))


def fisher_power(rate_a: float, rate_b: float, trials_a: int, trials_b: int,
                 threshold: float = ALPHA) -> float:
    """The probability that Fisher's exact test rejects (p < ``threshold``) when the true
    success rates are ``rate_a`` and ``rate_b``: exact, a sum over every outcome."""
    return sum(_binomial(a, trials_a, rate_a) * _binomial(b, trials_b, rate_b)
               for a in range(trials_a + 1) for b in range(trials_b + 1)
               if fisher_exact(a, trials_a, b, trials_b) < threshold)


def rank_test_power(shift: float, size_a: int, size_b: int, threshold: float = ALPHA,
                    samples: int = 20_000, seed: int = 0) -> float:
    """The probability that the exact Mann-Whitney test rejects (p < ``threshold``) when
    group a is normal with mean ``shift`` and group b standard normal (the shift is
    Cohen's d): a Monte-Carlo estimate from ``samples`` pairs of groups drawn with
    ``seed``, its standard error at most 0.5 / sqrt(samples)."""
    return _rejection_rate(*_normal_groups(size_a, size_b, samples, seed), shift,
                           threshold)


def shift_for_power(size_a: int, size_b: int, threshold: float = ALPHA,
                    power: float = 0.8, step: float = 0.05,
                    largest: float = 10.0) -> float:
    """The smallest shift, in steps of ``step`` standard deviations, that the exact
    Mann-Whitney test detects with probability ``power`` at ``threshold``
    (:func:`rank_test_power`, every shift on the same draws); infinite when no shift up
    to ``largest`` is (groups too small for the test to reject at that threshold)."""
    first, second = _normal_groups(size_a, size_b)
    for multiple in range(1, int(round(largest / step)) + 1):
        if _rejection_rate(first, second, multiple * step, threshold) >= power:
            return round(multiple * step, 10)
    return math.inf


def _normal_groups(size_a: int, size_b: int, samples: int = 20_000,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    generator = np.random.default_rng(seed)
    return (generator.standard_normal((samples, size_a, 1)),
            generator.standard_normal((samples, 1, size_b)))


def _rejection_rate(first: np.ndarray, second: np.ndarray, shift: float,
                    threshold: float) -> float:
    """The share of the pairs of groups (first shifted by ``shift``) on which the exact
    test, from the law of U without ties, gives p < ``threshold``."""
    u = (first + shift > second).sum(axis=(1, 2))
    law = u_distribution(first.shape[1], second.shape[2])
    lower, upper = np.cumsum(law), np.cumsum(law[::-1])[::-1]
    p_values = np.minimum(1.0, 2.0 * np.minimum(lower[u], upper[u]))
    return float(np.mean(p_values < threshold))


def rate_equivalence_power(rate: float, trials_a: int, trials_b: int, margin: float,
                           alpha: float = ALPHA) -> float:
    """The probability that :func:`rate_equivalence` shows two groups within ``margin``
    when both truly succeed at ``rate``: exact, a sum over every outcome."""
    return sum(_binomial(a, trials_a, rate) * _binomial(b, trials_b, rate)
               for a in range(trials_a + 1) for b in range(trials_b + 1)
               if rate_equivalence(a, trials_a, b, trials_b, margin, alpha).shown)


def shift_equivalence_power(values: Sequence[float], size_a: int, size_b: int,
                            margin: float, alpha: float = ALPHA, samples: int = 4_000,
                            seed: int = 0) -> float:
    """The probability that :func:`shift_equivalence` shows two groups within ``margin``
    when both are drawn from ``values`` (with replacement): no true difference, and the
    spread, ties and skew of the runs themselves. A Monte-Carlo estimate from
    ``samples`` pairs of groups drawn with ``seed``."""
    values = np.asarray(values, dtype=float)
    generator = np.random.default_rng(seed)
    first = values[generator.integers(0, len(values), (samples, size_a, 1))]
    second = values[generator.integers(0, len(values), (samples, 1, size_b))]
    low, high = shift_interval((first - second).reshape(samples, -1), size_a, size_b,
                               1.0 - 2.0 * alpha)
    return float(np.mean((low > -margin) & (high < margin)))


def _binomial(successes: int, trials: int, rate: float) -> float:
    failures = trials - successes
    return math.comb(trials, successes) * rate**successes * (1 - rate)**failures


def probability_of_improvement(first: Sequence[float], second: Sequence[float],
                               confidence: float = 0.95, resamples: int = 10_000,
                               seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y) + P(X = Y) / 2 for a value X of ``first`` and Y of ``second``: the
    probability of improvement of Agarwal et al. (2021), which is U / (n m) of the
    Mann-Whitney test. With a percentile-bootstrap interval that resamples each group
    apart (stratified), drawn with ``seed``."""
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    generator = np.random.default_rng(seed)
    draws = [resamples_of(values, resamples, generator) for values in (first, second)]
    low, high = percentile_bounds(_share_beaten(*draws), confidence)
    return float(_share_beaten(first[None], second[None])[0]), float(low), float(high)


def _share_beaten(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Row by row, the share of the pairs (x, y) with x > y, ties counting one half."""
    difference = first[:, :, None] - second[:, None, :]
    return ((difference > 0) + 0.5 * (difference == 0)).mean(axis=(1, 2))


def share_above(values: Sequence[float], thresholds: Sequence[float]) -> np.ndarray:
    """The share of ``values`` above each threshold, along the last axis of ``values``."""
    values = np.asarray(values, dtype=float)
    return (values[..., :, None] > np.asarray(thresholds, dtype=float)).mean(axis=-2)


def performance_profile(values: Sequence[float], thresholds: Sequence[float],
                        confidence: float = 0.95, resamples: int = 10_000,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The share of the runs whose score exceeds each threshold (the run-score
    distribution of Agarwal et al. 2021), and a pointwise percentile-bootstrap band over
    the runs, drawn with ``seed``."""
    values = np.asarray(values, dtype=float)
    generator = np.random.default_rng(seed)
    draws = resamples_of(values, resamples, generator)
    low, high = percentile_bounds(share_above(draws, thresholds), confidence)
    return share_above(values, thresholds), low, high

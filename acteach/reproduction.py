"""The comparison with the 2019 runs: what is measured per run, how each quantity is
tested, and the verdict each experiment's data can carry.

Quantities, per run (:mod:`acteach.record` defines them): the final return (the mean of
the last 5 epochs), solved (the final return reaches 195), reached 195 in at least one
epoch, collapsed (fell to the constant-action return and stayed there), the epochs it
took to reach 195, the area under its learning curve (its mean average return per epoch).

The **primary** quantity is the final return, the book's headline measure: its eight
difference tests, one per experiment, make one family; every other test of the table is
secondary, in a second family. Each family is Holm-adjusted on its own. Counts are
compared with Fisher's exact test and Newcombe's interval of the difference of the rates;
the other quantities with the exact Mann-Whitney test and, for values, the
Hodges-Lehmann shift with the interval that matches the test.

"Differs" is shown by a rejected test; agreement only by an equivalence test
(:mod:`acteach.evidence`), against margins fixed before the equivalence tests were first
computed (:data:`RETURN_MARGIN`, :data:`RATE_MARGIN`). An experiment is *reproduced* when
its final returns are shown equivalent and no test of it differs, *not reproduced* when
some test of it differs, and *inconclusive* otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .evidence import (ALPHA, Equivalence, cochran_mantel_haenszel, rate_equivalence,
                       shift_equivalence, shift_equivalence_power, van_elteren)
from .record import RunResult
from .results import ExperimentResults
from .stats import hodges_lehmann, fisher_exact, holm, mann_whitney, newcombe_interval

RETURN_MARGIN = 10.0
"""Final returns are called equivalent when the two codes' shift is shown to lie within
10: a twentieth of the 200-step cap, twice the gap between the cap and the 195 that counts
as solved; the largest shift the book would still call the same behaviour. Fixed before
any equivalence test was computed, though after the runs had been seen."""

RATE_MARGIN = 0.2
"""Success rates are called equivalent when their difference is shown to lie within
0.2, one run in five: the grain of the essay's counts. Five 2019 runs cannot show this
whatever they do (:func:`acteach.evidence.narrowest_rate_margin`), which the report
says."""

DIVERGED_SCORE = 0.0
"""A run whose losses stopped being numbers has no policy left; on the final return and
the area under the curve it scores 0, below every run that trained to its end (a
CartPole episode lasts at least 8 steps)."""


@dataclass(frozen=True)
class Quantity:
    """A per-run quantity and how two groups of runs are compared on it."""

    name: str
    measure: Callable[[RunResult], float]
    kind: Literal["count", "epochs", "value"]
    """``"count"``: a yes-or-no per run, compared as rates (Fisher's test); ``"epochs"``
    and ``"value"``: a number per run, compared by ranks (Mann-Whitney), with the median
    of each group."""
    margin: float | None = None
    """The equivalence margin of the difference, or None: not tested for
    equivalence."""
    primary: bool = False


def _never_is_last(run: RunResult) -> float:
    """Epochs to reach 195; a run that never did counts as slower than every run that
    did (ties with the others that never did), so the rank test needs no guess of when it
    would have."""
    epochs = run.epochs_to_solve()
    return math.inf if epochs is None else float(epochs)


def _scored(measure: Callable[[RunResult], float]) -> Callable[[RunResult], float]:
    """``measure``, with :data:`DIVERGED_SCORE` for a run that diverged."""
    def scored(run: RunResult) -> float:
        return DIVERGED_SCORE if run.diverged_at is not None else measure(run)
    return scored


scored_final_return = _scored(RunResult.final_return)
"""A run's final return, 0 for a run that diverged: the primary quantity's measure."""

QUANTITIES = (
    Quantity("final return", scored_final_return, "value",
             margin=RETURN_MARGIN, primary=True),
    Quantity("solved", RunResult.solved, "count", margin=RATE_MARGIN),
    Quantity("reached 195", lambda run: run.epochs_to_solve() is not None, "count"),
    Quantity("collapsed", lambda run: run.collapsed_at() is not None, "count"),
    Quantity("epochs to 195", _never_is_last, "epochs"),
    Quantity("area under curve", _scored(RunResult.area_under_curve), "value"),
)
PRIMARY, SOLVED = QUANTITIES[:2]


@dataclass(frozen=True)
class Comparison:
    """One quantity of one experiment: both groups' figures, the difference with its
    interval, the test, and the equivalence test where the quantity has a margin."""

    tag: str
    quantity: str
    primary: bool
    ours: str
    theirs: str
    effect: str
    test: str
    p_value: float
    equivalence: Equivalence | None
    adjusted_p: float
    """Holm-adjusted within the family: the primary tests, or the secondary ones."""

    @property
    def verdict(self) -> str:
        if self.adjusted_p < ALPHA:
            return "differs"
        if self.equivalence is not None and self.equivalence.shown:
            return "equivalent"
        return "inconclusive"


def compare(pairs: Iterable[tuple[ExperimentResults, ExperimentResults]]
            ) -> list[Comparison]:
    """Every quantity of every pair (an experiment's acteach runs, its 2019 runs or any
    other runs), the p-values Holm-adjusted within each family: the primary quantity's
    tests, and all the others."""
    rows = [_compare(quantity, first, second) for first, second in pairs
            for quantity in QUANTITIES]
    adjusted = [math.nan] * len(rows)
    for primary in (True, False):
        family = [index for index, row in enumerate(rows) if row.primary == primary]
        for index, p in zip(family, holm([rows[index].p_value for index in family])):
            adjusted[index] = p
    return [dataclasses.replace(row, adjusted_p=p) for row, p in zip(rows, adjusted)]


def _compare(quantity: Quantity, first: ExperimentResults,
             second: ExperimentResults) -> Comparison:
    """One quantity, its p-value not yet adjusted."""
    row = {"tag": first.spec.tag, "quantity": quantity.name,
           "primary": quantity.primary, "adjusted_p": math.nan}
    values = [quantity.measure(run) for run in first.runs]
    old = [quantity.measure(run) for run in second.runs]
    if quantity.kind == "count":
        counts = (sum(values), len(values), sum(old), len(old))
        difference, low, high = newcombe_interval(*counts)
        return Comparison(**row, ours=f"{counts[0]}/{counts[1]}",
                          theirs=f"{counts[2]}/{counts[3]}",
                          effect=f"{difference:+.2f} [{low:+.2f}, {high:+.2f}]",
                          test="Fisher exact", p_value=fisher_exact(*counts),
                          equivalence=(None if quantity.margin is None
                                       else rate_equivalence(*counts, quantity.margin)))
    u, p_value = mann_whitney(values, old)
    if quantity.kind == "epochs":
        # fewer epochs is better: the share of pairs the first group wins
        sooner = 1.0 - u / (len(values) * len(old))
        return Comparison(**row, ours=_median_epochs(values), theirs=_median_epochs(old),
                          effect=f"P(sooner) {sooner:.2f}", test="Mann-Whitney",
                          p_value=p_value, equivalence=None)
    shift, low, high = hodges_lehmann(values, old)
    return Comparison(**row, ours=f"{np.median(values):.1f}",
                      theirs=f"{np.median(old):.1f}",
                      effect=f"{shift:+.1f} [{low:+.1f}, {high:+.1f}]",
                      test="Mann-Whitney", p_value=p_value,
                      equivalence=(None if quantity.margin is None
                                   else shift_equivalence(values, old, quantity.margin)))


def _median_epochs(values: Sequence[float]) -> str:
    median = float(np.median(values))
    return "never" if math.isinf(median) else f"median {median:g}"


@dataclass(frozen=True)
class Verdict:
    """What one experiment's comparison concludes."""

    tag: str
    primary: Comparison
    differing: tuple[str, ...]
    """The quantities whose test says "differs"."""
    diverged: tuple[int, int]
    """Diverged runs: the first group's, the second's."""
    equivalence_power: float
    """How likely the primary equivalence test was to succeed had the two codes been
    the same (:func:`acteach.evidence.shift_equivalence_power` on the first group's
    final returns)."""

    @property
    def word(self) -> str:
        if self.differing:
            return "not reproduced"
        if self.primary.equivalence is not None and self.primary.equivalence.shown:
            return "reproduced"
        return "inconclusive"


def verdicts(pairs: Sequence[tuple[ExperimentResults, ExperimentResults]],
             comparisons: Sequence[Comparison] | None = None) -> list[Verdict]:
    """The verdict of each pair, from :func:`compare`'s rows (computed when not
    given)."""
    comparisons = compare(pairs) if comparisons is None else comparisons
    found = []
    for first, second in pairs:
        rows = {row.quantity: row for row in comparisons if row.tag == first.spec.tag}
        found.append(Verdict(
            tag=first.spec.tag, primary=rows[PRIMARY.name],
            differing=tuple(name for name, row in rows.items()
                            if row.verdict == "differs"),
            diverged=tuple(sum(run.diverged_at is not None for run in group.runs)
                           for group in (first, second)),
            equivalence_power=shift_equivalence_power(
                [PRIMARY.measure(run) for run in first.runs], len(first.runs),
                len(second.runs), PRIMARY.margin)))
    return found


@dataclass(frozen=True)
class Pooled:
    """The tests over every experiment at once: each stratum compared within itself."""

    odds_ratio: float
    """Mantel-Haenszel common odds ratio of solving, first groups against second."""
    rate_p: float
    """Cochran-Mantel-Haenszel test of success."""
    return_z: float
    """Van Elteren's standardised statistic on the final return (positive: the first
    groups end higher)."""
    return_p: float


def pooled(pairs: Sequence[tuple[ExperimentResults, ExperimentResults]]) -> Pooled:
    """Success and final return pooled over ``pairs``, one stratum per experiment."""
    tables = [(sum(map(SOLVED.measure, first.runs)), len(first.runs),
               sum(map(SOLVED.measure, second.runs)), len(second.runs))
              for first, second in pairs]
    strata = [([PRIMARY.measure(run) for run in first.runs],
               [PRIMARY.measure(run) for run in second.runs]) for first, second in pairs]
    return Pooled(*cochran_mantel_haenszel(tables), *van_elteren(strata))

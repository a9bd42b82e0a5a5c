"""The reproduction report: each experiment's runs here against the five 2019 runs,
quantity by quantity, with a test that fits each quantity; and the lesson of five seeds,
how much one group of five runs can say.

Quantities, per run (:mod:`acteach.record` defines them): solved (the mean of the last
5 epochs reaches 195); reached 195 in at least one epoch; collapsed (fell to the
constant-action return and stayed there); the epochs it took to reach 195; the area under
its learning curve (its mean average return per epoch).

Counts are compared with Fisher's exact test and Newcombe's interval for the difference
of the two rates; the other quantities with the exact Mann-Whitney test, the area under
the curve also with a bootstrap interval for the difference of the means. Every p-value
of one table is adjusted together (Holm-Bonferroni): the table's family is all its tests,
so "differs" is a conclusion about the whole table at the 5% level.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .original import load_2019_all
from .record import RunResult
from .results import ExperimentResults
from .runner import BOOK_SEEDS, load_cached
from .specs import SPECS, ExperimentSpec
from .stats import (bootstrap_difference, fisher_exact, holm, mann_whitney,
                    newcombe_interval)

ALPHA = 0.05
"""The family-wise error rate of a table: a verdict is "differs" when the Holm-adjusted
p-value is below it."""

WIDTH = 116
"""The width of the report's prose lines (its tables are as wide as their cells)."""

GROUP_SIZE = 5
"""The essay ran each experiment five times: the lesson of five seeds cuts the book's
seeds into groups of five."""

ESSAY_SUCCESSES = {"BSHA-A": 1, "OSHA-A": 3}
"""Successes out of five that the essay states in words: BSHA-A "fails to learn 4 times
out of 5", OSHA-A "2 times out of 5". It gives no count for the other experiments."""


@dataclass(frozen=True)
class Quantity:
    """A per-run quantity and how two groups of runs are compared on it."""

    name: str
    measure: Callable[[RunResult], float]
    kind: Literal["count", "epochs", "value"]
    """``"count"``: a yes-or-no per run, compared as rates (Fisher's test); ``"epochs"``
    and ``"value"``: a number per run, compared by ranks (Mann-Whitney), with the median
    of epochs or the mean of values."""


def _never_is_last(run: RunResult) -> float:
    """Epochs to reach 195; a run that never did counts as slower than every run that
    did (ties with the others that never did), so the rank test needs no guess of when it
    would have."""
    epochs = run.epochs_to_solve()
    return math.inf if epochs is None else float(epochs)


QUANTITIES = (
    Quantity("solved", RunResult.solved, "count"),
    Quantity("reached 195", lambda run: run.epochs_to_solve() is not None, "count"),
    Quantity("collapsed", lambda run: run.collapsed_at() is not None, "count"),
    Quantity("epochs to 195", _never_is_last, "epochs"),
    Quantity("area under curve", RunResult.area_under_curve, "value"),
)


@dataclass(frozen=True)
class Comparison:
    """One quantity of one experiment: both groups' figures, the effect with its interval,
    the test."""

    tag: str
    quantity: str
    ours: str
    theirs: str
    effect: str
    test: str
    p_value: float
    adjusted_p: float
    """Holm-adjusted over the table's family of tests."""

    @property
    def verdict(self) -> str:
        return "differs" if self.adjusted_p < ALPHA else "consistent"


def compare(pairs: Iterable[tuple[ExperimentResults, ExperimentResults]]
            ) -> list[Comparison]:
    """Every quantity of every pair (an experiment's acteach runs, its 2019 runs),
    the p-values Holm-adjusted together: the family is every test of the list."""
    rows = [_compare(quantity, ours, theirs) for ours, theirs in pairs
            for quantity in QUANTITIES]
    adjusted = holm([row.p_value for row in rows])
    return [dataclasses.replace(row, adjusted_p=p) for row, p in zip(rows, adjusted)]


def _compare(quantity: Quantity, ours: ExperimentResults,
             theirs: ExperimentResults) -> Comparison:
    """One quantity, its p-value not yet adjusted."""
    row = {"tag": ours.spec.tag, "quantity": quantity.name, "adjusted_p": math.nan}
    values = [quantity.measure(run) for run in ours.runs]
    old = [quantity.measure(run) for run in theirs.runs]
    if quantity.kind == "count":
        counts = (sum(values), len(values), sum(old), len(old))
        difference, low, high = newcombe_interval(*counts)
        return Comparison(**row, ours=f"{counts[0]}/{counts[1]}",
                          theirs=f"{counts[2]}/{counts[3]}",
                          effect=f"{difference:+.2f} [{low:+.2f}, {high:+.2f}]",
                          test="Fisher exact", p_value=fisher_exact(*counts))
    u, p_value = mann_whitney(values, old)
    if quantity.kind == "epochs":
        # fewer epochs is better: the share of pairs ours wins
        sooner = 1.0 - u / (len(values) * len(old))
        return Comparison(**row, ours=_median_epochs(values), theirs=_median_epochs(old),
                          effect=f"P(sooner) {sooner:.2f}", test="Mann-Whitney",
                          p_value=p_value)
    difference, low, high = bootstrap_difference(values, old)
    return Comparison(**row, ours=f"{np.mean(values):.1f}", theirs=f"{np.mean(old):.1f}",
                      effect=f"{difference:+.1f} [{low:+.1f}, {high:+.1f}]",
                      test="Mann-Whitney", p_value=p_value)


def _median_epochs(values: Sequence[float]) -> str:
    median = float(np.median(values))
    return "never" if math.isinf(median) else f"median {median:g}"


def group_successes(results: ExperimentResults, size: int = GROUP_SIZE) -> list[int]:
    """Runs solved in each disjoint group of ``size`` consecutive runs (in seed order:
    seeds 0-4, 5-9, ... for the book's seeds); a last group of fewer than ``size`` runs is
    left out."""
    solved = [run.solved() for run in results.runs]
    return [sum(solved[start:start + size])
            for start in range(0, len(solved) - size + 1, size)]


def report_text(ours: Iterable[ExperimentResults],
                theirs: dict[str, ExperimentResults]) -> str:
    """The whole report as stable plain text: the comparison table, then the lesson
    of five seeds.

    ``theirs`` maps each of ``ours``' tags to its 2019 runs
    (:func:`acteach.original.load_2019_all`).
    """
    ours = list(ours)
    pairs = [(experiment, theirs[experiment.spec.tag]) for experiment in ours]
    return "\n\n".join([_comparison_text(pairs), _five_seeds_text(pairs)])


def _comparison_text(pairs: list[tuple[ExperimentResults, ExperimentResults]]) -> str:
    comparisons = compare(pairs)
    header = ("experiment", "quantity", "acteach", "2019", "acteach - 2019 [95%]",
              "test", "p", "Holm p", "verdict")
    rows = [header] + [(row.tag if index % len(QUANTITIES) == 0 else "", row.quantity,
                        row.ours, row.theirs, row.effect, row.test, _p(row.p_value),
                        _p(row.adjusted_p), row.verdict)
                       for index, row in enumerate(comparisons)]
    differs = sum(row.verdict == "differs" for row in comparisons)
    notes = (
        f"acteach: {_seeds_text(pairs)}; 2019: the 5 logged runs of each experiment "
        "(not seeded). Counts: Fisher's exact test; the interval is Newcombe's, for the "
        "difference of the rates. Epochs to 195 and area under curve (mean average "
        "return per epoch): exact Mann-Whitney test. P(sooner): the share of (acteach, "
        "2019) pairs of runs in which the acteach run reached 195 in fewer epochs, ties "
        "counting one half (a run that never reached 195 is the slowest). The area's "
        "interval is a bootstrap of the difference of the means. Multiple comparisons: "
        f"Holm-Bonferroni over the table's {len(comparisons)} tests ({len(pairs)} "
        f"experiment{'s' if len(pairs) > 1 else ''} x {len(QUANTITIES)} quantities). "
        f"\"differs\": Holm p < {ALPHA}; \"consistent\": no difference shown at that "
        f"level, which is not proof of equality. {differs} of {len(comparisons)} differ."
    )
    return "\n".join(
        [_columns(rows, numeric=(2, 3, 6, 7)), "", textwrap.fill(notes, WIDTH)])


def _five_seeds_text(pairs: list[tuple[ExperimentResults, ExperimentResults]]) -> str:
    rows = [("experiment", f"solved per group of {GROUP_SIZE} seeds", "fewest-most",
             "all seeds", "essay", "2019", "groups as 2019")]
    for ours, theirs in pairs:
        groups = group_successes(ours)
        old = theirs.successes()
        rows.append((ours.spec.tag, " ".join(map(str, groups)) or "-",
                     f"{min(groups)}-{max(groups)}" if groups else "-",
                     f"{ours.successes()}/{len(ours.runs)}",
                     (f"{ESSAY_SUCCESSES[ours.spec.tag]}/5"
                      if ours.spec.tag in ESSAY_SUCCESSES else "-"),
                     f"{old}/{len(theirs.runs)}",
                     f"{groups.count(old)} of {len(groups)}"))
    title = ("The lesson of five seeds: runs solved in each disjoint group of "
             f"{GROUP_SIZE} consecutive seeds, beside the essay's count and the "
             "2019 runs' count.")
    return "\n".join([textwrap.fill(title, WIDTH), _columns(rows, numeric=(3, 4, 5))])


def _columns(rows: list[tuple[str, ...]], numeric: tuple[int, ...]) -> str:
    """Rows of cells as aligned columns: ``numeric`` columns right-aligned, the others
    left-aligned."""
    widths = [max(len(row[column]) for row in rows) for column in range(len(rows[0]))]
    return "\n".join(
        "  ".join(cell.rjust(width) if column in numeric else cell.ljust(width)
                  for column, (cell, width) in enumerate(zip(row, widths))).rstrip()
        for row in rows)


def _p(value: float) -> str:
    return f"{value:.3f}" if value >= 0.001 else f"{value:.1e}"


def _seeds_text(pairs: list[tuple[ExperimentResults, ExperimentResults]]) -> str:
    seeds = {tuple(ours.seeds) for ours, _ in pairs}
    if len(seeds) > 1:
        return "each experiment's own seeds"
    (seeds,) = seeds
    return f"{len(seeds)} seeds ({seed_ranges(seeds)})"


def seed_ranges(seeds: Sequence[int], separator: str = " ") -> str:
    """Seeds in increasing order, as runs of consecutive ones: ``0-4 7 9-29``."""
    ranges: list[list[int]] = []
    for seed in sorted(set(seeds)):
        if ranges and seed == ranges[-1][1] + 1:
            ranges[-1][1] = seed
        else:
            ranges.append([seed, seed])
    return separator.join(str(low) if low == high else f"{low}-{high}"
                          for low, high in ranges)


class MissingRunsError(ValueError):
    """Some runs the report needs are not in the results cache; the message says which,
    and how to train them."""


def cached_results(specs: Sequence[ExperimentSpec], seeds: Sequence[int]
                   ) -> dict[str, ExperimentResults]:
    """The runs of ``specs`` x ``seeds`` from the results cache, without training
    anything, or :class:`MissingRunsError` naming every missing run and the command that
    trains them."""
    runs = {spec.tag: [load_cached(spec, seed) for seed in seeds] for spec in specs}
    missing = {tag: [seed for seed, run in zip(seeds, found) if run is None]
               for tag, found in runs.items()}
    missing = {tag: absent for tag, absent in missing.items() if absent}
    if missing:
        listed = "; ".join(f"{tag} seed{'s' if len(absent) > 1 else ''} "
                           f"{seed_ranges(absent)}"
                           for tag, absent in missing.items())
        option = ("" if list(seeds) == list(BOOK_SEEDS)
                  else " --seeds " + " ".join(map(str, seeds)))
        tags = "" if list(missing) == list(SPECS) else " " + " ".join(missing)
        count = sum(map(len, missing.values()))
        raise MissingRunsError(f"{count} run{'s are' if count > 1 else ' is'} not in "
                               f"the cache ({listed}); "
                               f"train {'them' if count > 1 else 'it'} with: "
                               f"python -m acteach run{tags}{option}")
    return {spec.tag: ExperimentResults(spec, runs[spec.tag]) for spec in specs}


def cached_report(specs: Sequence[ExperimentSpec],
                  seeds: Sequence[int] = BOOK_SEEDS) -> str:
    """:func:`report_text` of the cached runs of ``specs`` x ``seeds`` against
    the 2019 runs; what ``python -m acteach report`` prints. Trains nothing:
    :class:`MissingRunsError` if a run is not cached."""
    without = [spec.tag for spec in specs if spec.tag not in SPECS]
    if without:
        raise ValueError(f"no 2019 runs of {', '.join(without)}; the 2019 runs are of: "
                         f"{', '.join(SPECS)}")
    ours = cached_results(specs, seeds)
    return report_text(ours.values(), load_2019_all())

"""The reproduction report as plain text: each experiment's runs here against the five
2019 runs, quantity by quantity (:mod:`acteach.reproduction` says how each is tested),
the verdict each experiment's data can carry, the tests pooled over the experiments, the
power of each kind of test, and the lesson of five seeds: how much one group of five runs
can say.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable, Sequence

from .errors import ActeachError, UnknownExperimentError
from .evidence import (ALPHA, fisher_power, narrowest_rate_margin, rate_equivalence_power,
                       shift_for_power)
from .original import load_2019_all
from .reproduction import (QUANTITIES, RATE_MARGIN, RETURN_MARGIN, Comparison, compare,
                           pooled, verdicts)
from .results import ExperimentResults
from .runner import BOOK_SEEDS, finished_run
from .experiments import SPECS
from .specs import ExperimentSpec

WIDTH = 96
"""The width of the report's prose lines (its tables are as wide as their cells)."""

GROUP_SIZE = 5
"""The essay ran each experiment five times: the lesson of five seeds cuts the book's
seeds into groups of five."""

ESSAY_SUCCESSES = {"BSHA-A": 1, "OSHA-A": 3}
"""Successes out of five that the essay states in words: BSHA-A "fails to learn 4 times
out of 5", OSHA-A "2 times out of 5". It gives no count for the other experiments."""

POWER_RATES = ((0.2, 0.8), (0.5, 0.9))
"""True success rates, one code against the other, at which the report gives the
power of Fisher's test: "fails 4 times out of 5" against "works 4 times out of 5", and a
design that usually works against one that nearly always does."""


def group_successes(results: ExperimentResults, size: int = GROUP_SIZE) -> list[int]:
    """Runs solved in each disjoint group of ``size`` consecutive runs (in seed order:
    seeds 0-4, 5-9, ... for the book's seeds); a last group of fewer than ``size`` runs is
    left out."""
    solved = [run.solved() for run in results.runs]
    return [sum(solved[start:start + size])
            for start in range(0, len(solved) - size + 1, size)]


def report_text(ours: Iterable[ExperimentResults],
                theirs: dict[str, ExperimentResults]) -> str:
    """The whole report as stable plain text: the comparison table, the verdicts, the
    pooled tests, the power of the tests, then the lesson of five seeds.

    ``theirs`` maps each of ``ours``' tags to its 2019 runs
    (:func:`acteach.original.load_2019_all`).
    """
    ours = list(ours)
    pairs = [(experiment, theirs[experiment.spec.tag]) for experiment in ours]
    comparisons = compare(pairs)
    pooled_text = [_pooled_text(pairs)] if len(pairs) > 1 else []
    return "\n\n".join([_comparison_text(pairs, comparisons),
                         _verdicts_text(pairs, comparisons), *pooled_text,
                         _power_text(pairs, comparisons), _five_seeds_text(pairs)])


def _comparison_text(pairs: list[tuple[ExperimentResults, ExperimentResults]],
                     comparisons: list[Comparison]) -> str:
    header = ("quantity", "acteach", "2019", "difference [95%]", "p", "Holm p", "verdict")
    rows = [header] + [(row.quantity + (" *" if row.primary else ""), row.ours,
                        row.theirs, row.effect, _p(row.p_value), _p(row.adjusted_p),
                        row.verdict) for row in comparisons]
    header_line, *lines = _columns(rows, numeric=(1, 2, 4, 5)).splitlines()
    table = ["  " + header_line]
    for index, (line, row) in enumerate(zip(lines, comparisons)):
        if index % len(QUANTITIES) == 0:
            table.append(row.tag)
        table.append("  " + line)
    primary = sum(row.primary for row in comparisons)
    notes = (
        f"acteach: {_seeds_text(pairs)}; 2019: the 5 logged runs of each experiment "
        "(not seeded). * the primary quantity. Final return and area under curve (mean "
        "average return per epoch): medians, the Hodges-Lehmann shift with the interval "
        "of the exact Mann-Whitney test; a diverged run scores 0. Counts: Fisher's exact "
        "test, Newcombe's interval of the difference of the rates. Epochs to 195: exact "
        "Mann-Whitney test; P(sooner) is the share of (acteach, 2019) pairs of runs in "
        "which the acteach run reached 195 in fewer epochs, ties counting one half (a "
        "run that never reached 195 is the slowest). Holm-Bonferroni within two "
        f"families: {_tests(primary, 'primary')}, "
        f"{_tests(len(comparisons) - primary, 'other')}. \"differs\": Holm p < {ALPHA}. "
        "\"equivalent\": the 90% interval of the difference lies inside the margin, "
        f"+-{RETURN_MARGIN:g} for the final return and +-{RATE_MARGIN:g} for the success "
        "rate (two one-sided tests at 5%). \"inconclusive\": neither, which is not "
        "agreement."
    )
    return "\n".join([*table, "", textwrap.fill(notes, WIDTH)])


def _verdicts_text(pairs: list[tuple[ExperimentResults, ExperimentResults]],
                   comparisons: list[Comparison]) -> str:
    found = verdicts(pairs, comparisons)
    rows = [("experiment", "final return shift [90%]", "P(equivalent)", "differs",
             "diverged", "verdict")]
    for verdict in found:
        equivalence = verdict.primary.equivalence
        rows.append((verdict.tag,
                     f"{equivalence.estimate:+.1f} [{equivalence.low:+.1f}, "
                     f"{equivalence.high:+.1f}]",
                     f"{verdict.equivalence_power:.2f}",
                     ", ".join(verdict.differing) or "-",
                     f"{verdict.diverged[0]} / {verdict.diverged[1]}", verdict.word))
    counts = {word: sum(verdict.word == word for verdict in found)
              for word in ("reproduced", "not reproduced", "inconclusive")}
    title = (f"Verdicts. \"reproduced\": the final returns are equivalent (within "
             f"+-{RETURN_MARGIN:g}) and no quantity differs; \"not reproduced\": some "
             "quantity differs; \"inconclusive\": neither. Each equivalence test is at "
             "5%, so \"every experiment reproduced\" would need all of them (the "
             "intersection-union principle, no adjustment). P(equivalent): the chance of "
             "showing equivalence had both codes drawn their final returns from the "
             "acteach runs (4 000 draws). Diverged runs: acteach / 2019. "
             + ", ".join(f"{count} {word}" for word, count in counts.items()) + ".")
    return "\n".join([textwrap.fill(title, WIDTH), _columns(rows, numeric=(2,))])


def _pooled_text(pairs: list[tuple[ExperimentResults, ExperimentResults]]) -> str:
    result = pooled(pairs)
    ours = sum(len(first.runs) for first, _ in pairs)
    old = sum(len(second.runs) for _, second in pairs)
    return textwrap.fill(
        f"Pooled over the {len(pairs)} experiments "
        f"({ours} acteach runs, {old} of 2019), each compared within itself. Solved: "
        f"Mantel-Haenszel common odds ratio {result.odds_ratio:.2f}, Cochran-Mantel-"
        f"Haenszel p = {_p(result.rate_p)}. Final return: van Elteren's stratified "
        f"rank test, Z = {result.return_z:+.2f} (positive: acteach ends higher), "
        f"p = {_p(result.return_p)}.", WIDTH)


def _power_text(pairs: list[tuple[ExperimentResults, ExperimentResults]],
                comparisons: list[Comparison]) -> str:
    """What the tests could detect at the runs' sizes (those of the first pair)."""
    ours, old = len(pairs[0][0].runs), len(pairs[0][1].runs)
    secondary = sum(not row.primary for row in comparisons)
    primary = len(comparisons) - secondary
    strictest = ALPHA / secondary
    rates = "; ".join(
        f"{low} against {high} with probability {fisher_power(low, high, ours, old):.2f} "
        f"at {ALPHA} and "
        f"{fisher_power(low, high, ours, old, strictest):.2f} at {ALPHA} / {secondary}"
        for low, high in POWER_RATES)
    return textwrap.fill(
        f"Power, {ours} runs against {old}; a family's first threshold is {ALPHA} "
        f"divided by its number of tests. Fisher's test detects true success rates of "
        f"{rates}. The Mann-Whitney test detects a shift of normal values with "
        f"probability 0.8 once it is {shift_for_power(ours, old):.1f} standard "
        f"deviations at {ALPHA}, {shift_for_power(ours, old, ALPHA / primary):.1f} at "
        f"{ALPHA} / {primary}. Equal success rates are shown within +-{RATE_MARGIN:g} "
        f"with probability {rate_equivalence_power(0.5, ours, old, RATE_MARGIN):.2f} at "
        f"a rate of 0.5: no outcome of {ours} and {old} runs could show a margin "
        f"narrower than {narrowest_rate_margin(ours, old):.2f}.", WIDTH)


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


def _tests(count: int, kind: str) -> str:
    return f"the {kind} test" if count == 1 else f"the {count} {kind} tests"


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


class MissingRunsError(ActeachError, ValueError):
    """Some runs the report needs are not in the results cache; the message says which,
    and how to train them."""


def cached_results(specs: Sequence[ExperimentSpec], seeds: Sequence[int]
                   ) -> dict[str, ExperimentResults]:
    """The runs of ``specs`` x ``seeds`` from the results cache (or, with
    ``ACTEACH_REPLAY=1``, the book's stored results: :func:`acteach.runner.finished_run`),
    without training anything, or :class:`MissingRunsError` naming every missing run and
    the command that trains them."""
    runs = {spec.tag: [finished_run(spec, seed) for seed in seeds] for spec in specs}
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
        raise UnknownExperimentError(f"no 2019 runs of {', '.join(without)}; "
                                     f"the 2019 runs are of: {', '.join(SPECS)}")
    ours = cached_results(specs, seeds)
    return report_text(ours.values(), load_2019_all())

"""Learning curves: thin per-seed lines, and the mean over seeds with a 95% bootstrap
band; the book's runs against the 2019 runs, curve by curve and as whole distributions
of final returns."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import EngFormatter

from .evidence import performance_profile, share_above
from .record import SOLVED
from .report import ESSAY_SUCCESSES, GROUP_SIZE, group_successes
from .results import ExperimentResults
from .stats import resamples_of

METRICS = {"average_return": "average return", "actor_loss": "actor loss",
           "critic_loss": "critic loss"}
SEEDS_IN_LEGEND = 5
"""Up to this many runs, the legend names each seed's line; beyond it, one entry stands
for all of them."""


def metric_matrix(results: ExperimentResults, metric: str) -> np.ndarray:
    """Seeds x epochs of a metric (or of ``"env_steps"``), NaN-padded where a run stopped
    early (it diverged)."""
    if metric not in METRICS and metric != "env_steps":
        raise ValueError(f"metric must be one of {', '.join(METRICS)}, env_steps; "
                         f"got {metric!r}")
    rows = [getattr(run, metric) for run in results.runs]
    matrix = np.full((len(rows), max(map(len, rows), default=0)), np.nan)
    for index, row in enumerate(rows):
        matrix[index, :len(row)] = row
    return matrix


RUN_BAND = (0.1, 0.9)
"""The quantiles of the runs that :func:`plot_against_2019` shades: where 80% of the
book's runs lie, epoch by epoch, and so where one more run of the same code would fall
80% of the time; the band a single 2019 run is read against (the mean's band is for
means)."""


def run_band(matrix: np.ndarray, quantiles: tuple[float, float] = RUN_BAND
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per-epoch quantiles over seeds (NaN where no seed reached the epoch)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanquantile(matrix, quantiles, axis=0)
    return low, high


def mean_band(matrix: np.ndarray, confidence: float = 0.95, resamples: int = 2000,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-epoch mean over seeds and a percentile-bootstrap interval of that mean
    (resampling seeds)."""
    draws = resamples_of(matrix, resamples, np.random.default_rng(seed))
    with warnings.catch_warnings():
        # epochs that no seed reached are NaN, as intended
        warnings.simplefilter("ignore", RuntimeWarning)
        means = np.nanmean(draws, axis=1)
        tail = (1.0 - confidence) / 2.0
        low, high = np.nanquantile(means, [tail, 1.0 - tail], axis=0)
        return np.nanmean(matrix, axis=0), low, high


def _mean_steps(results: ExperimentResults) -> np.ndarray:
    """Per epoch, the mean over seeds of the environment steps taken by its end."""
    with warnings.catch_warnings():
        # epochs that no seed reached are NaN, as intended
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(metric_matrix(results, "env_steps"), axis=0)


def _panels(axes, count: int):
    """The figure, one axis per metric (new ones, or the caller's), and whether the figure
    is new."""
    if axes is None:
        figure, grid = plt.subplots(1, count,
                                    figsize=(4.2 * count + 1.2, 3.4), squeeze=False)
        return figure, grid[0], True
    return axes[0].figure, axes, False


def _legend(axes, own_figure: bool, fontsize: str) -> None:
    """On a figure of our own the legend goes right of the last panel, where it hides no
    curve; in the caller's axes it goes inside the first panel."""
    if own_figure:
        handles, labels = axes[0].get_legend_handles_labels()
        axes[-1].legend(handles, labels, fontsize=fontsize, loc="upper left",
                        bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    else:
        axes[0].legend(fontsize=fontsize, loc="best")


def plot_experiment(results: ExperimentResults,
                    metrics: Sequence[str] = tuple(METRICS), axes=None):
    """One panel per metric for one experiment; returns the figure."""
    figure, axes, own_figure = _panels(axes, len(metrics))
    for axis, metric in zip(axes, metrics):
        matrix = metric_matrix(results, metric)
        epochs = np.arange(1, matrix.shape[1] + 1)
        for index, (seed, row) in enumerate(zip(results.seeds, matrix)):
            if len(results.runs) <= SEEDS_IN_LEGEND:
                label = f"seed {seed}"
            else:
                label = (f"{len(results.runs)} seeds, one line each" if index == 0
                         else None)
            axis.plot(epochs, row, linewidth=0.8, alpha=0.45, label=label)
        mean, low, high = mean_band(matrix)
        axis.plot(epochs, mean, color="black", linewidth=2.0, label="mean")
        axis.fill_between(epochs, low, high, color="black", alpha=0.15, linewidth=0,
                          label="95% interval")
        if metric == "average_return":
            axis.axhline(SOLVED, color="tab:green", linestyle="--", linewidth=1.0,
                         label="solved (195)")
        axis.set_xlabel("epoch")
        axis.set_ylabel(METRICS[metric])
        axis.set_title(f"{results.spec.tag}: {METRICS[metric]}")
    _legend(axes, own_figure, "x-small")
    figure.tight_layout()
    return figure


def plot_comparison(experiments: Sequence[ExperimentResults],
                    metrics: Sequence[str] = tuple(METRICS),
                    axes=None, x: str = "epoch"):
    """Mean and 95% band of several experiments, one panel per metric; returns the figure.

    ``x="env_steps"`` puts each epoch at the mean number of environment steps its seeds
    had taken, which compares algorithms whose epochs mean different things (batch
    and online).
    """
    if x not in ("epoch", "env_steps"):
        raise ValueError(f"x must be 'epoch' or 'env_steps'; got {x!r}")
    figure, axes, own_figure = _panels(axes, len(metrics))
    for axis, metric in zip(axes, metrics):
        for results in experiments:
            mean, low, high = mean_band(metric_matrix(results, metric))
            position = (np.arange(1, len(mean) + 1) if x == "epoch"
                        else _mean_steps(results))
            line, = axis.plot(position, mean, linewidth=1.8, label=results.spec.tag)
            axis.fill_between(position, low, high, color=line.get_color(), alpha=0.15,
                              linewidth=0)
        if metric == "average_return":
            axis.axhline(SOLVED, color="tab:green", linestyle="--", linewidth=1.0)
        axis.set_xlabel("epoch" if x == "epoch" else "environment steps")
        axis.set_ylabel(METRICS[metric])
        axis.set_title(METRICS[metric])
    _legend(axes, own_figure, "small")
    figure.tight_layout()
    return figure


def plot_against_2019(ours: ExperimentResults, theirs: ExperimentResults, axes=None):
    """Average return of one experiment: each 2019 run as a thin line, the mean over
    the book's seeds with its 95% band, and the band where 80% of the book's runs lie
    (:data:`RUN_BAND`); against epochs (left panel) and environment steps (right panel).
    Returns the figure.

    Against steps, each 2019 run sits at its own logged step counts and the mean
    at the seeds' mean step count. (The 2019 counter counts every simulated step,
    including the end of a batch's last episode that was cut off.)
    """
    figure, axes, own_figure = _panels(axes, 2)
    returns = metric_matrix(ours, "average_return")
    mean, low, high = mean_band(returns)
    runs_low, runs_high = run_band(returns)
    old_returns, old_steps = (metric_matrix(theirs, "average_return"),
                              metric_matrix(theirs, "env_steps"))
    for axis, x in zip(axes, ("epoch", "env_steps")):
        for index, (returns, steps) in enumerate(zip(old_returns, old_steps)):
            position = np.arange(1, len(returns) + 1) if x == "epoch" else steps
            axis.plot(position, returns, color="tab:red", linewidth=0.7, alpha=0.6,
                      label=f"2019 runs ({len(theirs.runs)})" if index == 0 else None)
        position = np.arange(1, len(mean) + 1) if x == "epoch" else _mean_steps(ours)
        axis.fill_between(position, runs_low, runs_high, color="tab:blue", alpha=0.12,
                          linewidth=0, label="80% of acteach runs")
        axis.plot(position, mean, color="black", linewidth=1.8,
                  label=f"acteach mean ({len(ours.runs)} seeds)")
        axis.fill_between(position, low, high, color="black", alpha=0.15, linewidth=0,
                          label="95% interval")
        axis.axhline(SOLVED, color="tab:green", linestyle="--", linewidth=1.0,
                     label="solved (195)")
        axis.set_xlabel("epoch" if x == "epoch" else "environment steps")
        if x == "env_steps":
            # 150k, not 150000 running into its neighbour
            axis.xaxis.set_major_formatter(EngFormatter(sep=""))
        axis.set_ylabel(METRICS["average_return"])
        axis.set_title(f"{ours.spec.tag}: acteach and 2019")
    _legend(axes, own_figure, "small")
    figure.tight_layout()
    return figure


def plot_five_seeds(experiments: Sequence[ExperimentResults],
                    original: Mapping[str, ExperimentResults], axis=None):
    """The lesson of five seeds: per experiment, one dot per disjoint group of five
    seeds at the number of runs it solved (dots side by side where groups agree),
    beside the 2019 runs' count and the essay's. Returns the figure."""
    if axis is None:
        _, axis = plt.subplots(figsize=(1.1 * len(experiments) + 2.6, 3.6))
    figure = axis.figure
    for column, results in enumerate(experiments):
        groups = group_successes(results)
        for solved in sorted(set(groups)):
            count = groups.count(solved)
            offsets = (np.arange(count) - (count - 1) / 2) * 0.11
            axis.scatter(column + offsets, [solved] * count, s=22, color="0.35", zorder=3,
                         label=f"a group of {GROUP_SIZE} seeds")
        axis.hlines(original[results.spec.tag].successes(), column - 0.4, column + 0.4,
                    color="tab:red", linewidth=2.0, label="2019 runs")
        if results.spec.tag in ESSAY_SUCCESSES:
            axis.scatter([column + 0.42], [ESSAY_SUCCESSES[results.spec.tag]], marker="D",
                         s=36, facecolors="none", edgecolors="tab:blue", zorder=4,
                         label="the essay")
    handles, labels = axis.get_legend_handles_labels()
    # every column labels its marks; the legend shows each kind once
    unique = dict(zip(labels, handles))
    axis.legend(unique.values(), unique.keys(), fontsize="small", loc="upper left",
                bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    axis.set_xticks(range(len(experiments)),
                    [results.spec.tag for results in experiments],
                    rotation=30, ha="right")
    axis.set_yticks(range(GROUP_SIZE + 1))
    axis.set_ylim(-0.5, GROUP_SIZE + 0.5)
    axis.set_ylabel(f"runs solved out of {GROUP_SIZE}")
    axis.set_title(f"Runs solved by each group of {GROUP_SIZE} seeds")
    figure.tight_layout()
    return figure


def plot_forest(rows: Sequence[str],
                measures: Mapping[str, Sequence[tuple[float, float, float]]],
                shown: Mapping[str, Sequence[bool]] | None = None,
                legend: tuple[str, str] = ("", ""), axes=None):
    """A forest plot: one line per effect (``rows``, top to bottom), one panel per measure
    (its axis label -> each row's estimate, low and high end of its interval), each
    estimate a dot on its interval and 0, no effect, a dashed line. Returns the figure.

    ``shown`` (keyed like ``measures``) fills the dots of the effects that a test shows
    and leaves the others open; ``legend`` says so in words (filled, open).
    """
    figure, axes, own_figure = _panels(axes, len(measures))
    # room for the rows' names on the left, a line per effect whatever their number
    if own_figure:
        figure.set_size_inches(3.0 * len(measures) + 2.6, 0.36 * len(rows) + 1.3)
    positions = np.arange(len(rows))[::-1]
    for index, (axis, (label, values)) in enumerate(zip(axes, measures.items())):
        estimate, low, high = (np.array(column, dtype=float) for column in zip(*values))
        filled = np.asarray((shown or {}).get(label, [True] * len(rows)), dtype=bool)
        axis.axvline(0.0, color="0.5", linestyle="--", linewidth=1.0, zorder=1)
        axis.hlines(positions, low, high, color="black", linewidth=1.6, zorder=2)
        for mask, face, name in ((filled, "black", legend[0]),
                                 (~filled, "white", legend[1])):
            axis.scatter(estimate[mask], positions[mask], s=34, facecolors=face,
                         edgecolors="black", zorder=3, label=name or None)
        # the rows' names beside the first panel of each row of panels
        spec = axis.get_subplotspec()
        axis.set_yticks(positions, rows if (spec.is_first_col() if spec else index == 0)
                        else [])
        axis.set_ylim(-0.6, len(rows) - 0.4)
        axis.grid(axis="x", alpha=0.3)
        axis.set_xlabel(label)
    if any(legend):
        _legend(axes, own_figure, "small")
    figure.tight_layout()
    return figure


def plot_profiles(rows: Sequence[tuple[str, Sequence[float], Sequence[float]]],
                  thresholds: Sequence[float], columns: int = 4):
    """Performance profiles, one panel per experiment: the share of the book's runs whose
    score exceeds each threshold with its 95% bootstrap band, and the 2019 runs' share as
    a step line. ``rows`` are (tag, the book's scores, the 2019 scores). Returns the
    figure."""
    count = len(rows)
    figure, axes = plt.subplots(-(-count // columns), columns, sharex=True, sharey=True,
                                figsize=(2.9 * columns, 2.5 * -(-count // columns)),
                                squeeze=False)
    for axis, (tag, ours, theirs) in zip(axes.flat, rows):
        share, low, high = performance_profile(ours, thresholds)
        axis.fill_between(thresholds, low, high, color="0.8", step="post",
                          label="95% bootstrap band")
        axis.step(thresholds, share, where="post", color="black",
                  label=f"the book's {len(ours)} runs")
        axis.step(thresholds, share_above(theirs, thresholds),
                  where="post", color="tab:red", label=f"{len(theirs)} 2019 runs")
        axis.axvline(SOLVED, color="tab:green", linestyle="--", linewidth=0.8)
        axis.set_title(tag, fontsize="medium")
    for axis in axes.flat[count:]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("final return above")
    for axis in axes[:, 0]:
        axis.set_ylabel("share of runs")
    axes.flat[0].legend(fontsize="x-small", loc="lower left")
    figure.tight_layout()
    return figure

"""How the runs of an experiment are summarised: success counts, intervals, tables.

Nothing here is imported by training, so changing a summary never invalidates the results
cache. The record of one run and the measures read off it are in :mod:`acteach.record`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .record import RunResult
from .specs import ExperimentSpec
from .stats import bootstrap_interval, interquartile_mean, wilson_interval


@dataclass
class ExperimentResults:
    """All runs of one experiment, in seed order."""

    spec: ExperimentSpec
    runs: list[RunResult]

    @property
    def seeds(self) -> list[int]:
        return [run.seed for run in self.runs]

    def successes(self) -> int:
        return sum(run.solved() for run in self.runs)

    def success_interval(self, confidence: float = 0.95) -> tuple[float, float]:
        """Wilson score interval for the success probability, from successes out
        of runs."""
        return wilson_interval(self.successes(), len(self.runs), confidence)

    def final_returns(self) -> np.ndarray:
        return np.array([run.final_return() for run in self.runs])

    def iqm(self, confidence: float = 0.95, resamples: int = 10_000,
            seed: int = 0) -> tuple[float, float, float]:
        """Interquartile mean of the final returns over runs, with a
        percentile-bootstrap interval."""
        return bootstrap_interval(self.final_returns(), interquartile_mean, confidence,
                                  resamples, seed)

    def summary(self) -> dict:
        """Plain-data summary: per-seed figures and the experiment's success count,
        interval and IQM."""
        low, high = self.success_interval()
        iqm, iqm_low, iqm_high = self.iqm()
        return {
            "tag": self.spec.tag,
            "seeds": self.seeds,
            "final_return": [round(run.final_return(), 1) for run in self.runs],
            "epochs_to_195": [run.epochs_to_solve() for run in self.runs],
            "diverged_at": [run.diverged_at for run in self.runs],
            "successes": self.successes(),
            "runs": len(self.runs),
            "success_interval": (round(low, 2), round(high, 2)),
            "iqm_final_return": (round(iqm, 1), round(iqm_low, 1), round(iqm_high, 1)),
        }

    def summary_text(self) -> str:
        """The summary as the notebooks print it."""
        info = self.summary()
        lines = [f"{self.spec.tag}: {info['successes']}/{info['runs']} runs solved "
                 f"(95% interval {info['success_interval'][0]:.2f}-"
                 f"{info['success_interval'][1]:.2f}); "
                 f"IQM of final returns {info['iqm_final_return'][0]:.1f} "
                 f"[{info['iqm_final_return'][1]:.1f}, "
                 f"{info['iqm_final_return'][2]:.1f}]"]
        lines.append(f"  {'seed':>4}  {'final return':>12}  "
                     f"{'epochs to 195':>13}  {'solved':>6}")
        for run in self.runs:
            to_solve = run.epochs_to_solve()
            status = ("yes" if run.solved()
                      else ("diverged" if run.diverged_at is not None else "no"))
            lines.append(f"  {run.seed:>4}  {run.final_return():>12.1f}  "
                         f"{'-' if to_solve is None else to_solve:>13}  {status:>6}")
        return "\n".join(lines)


STEP_MILESTONES = (25_000, 50_000, 75_000, 100_000)
"""Environment-step counts at which the notebooks compare experiments whose epochs mean
different amounts."""


def returns_at_steps_text(experiments: Sequence[ExperimentResults],
                          milestones: Sequence[int] = STEP_MILESTONES) -> str:
    """A table: per experiment and milestone, the mean over runs of
    :meth:`RunResult.return_at_steps`, with "(k of n)" where only k of the n runs took
    that many steps, and "-" where none did."""
    lines = [f"{'':<13}" + "".join(f"{f'{steps:,} steps':>17}" for steps in milestones)]
    for experiment in experiments:
        cells = []
        for steps in milestones:
            values = [value
                      for value in (run.return_at_steps(steps) for run in experiment.runs)
                      if value is not None]
            cell = f"{sum(values) / len(values):.1f}" if values else "-"
            if values and len(values) < len(experiment.runs):
                cell += f" ({len(values)} of {len(experiment.runs)})"
            cells.append(cell)
        lines.append(
            f"{experiment.spec.tag:<13}" + "".join(f"{cell:>17}" for cell in cells))
    return "\n".join(lines)


def after_solving_text(experiments: Sequence[ExperimentResults]) -> str:
    """A table: per experiment and seed, :meth:`RunResult.after_solving` as "held/epochs
    lowest" ("-": never 195). The experiments share the seeds of the first one."""
    lines = [
        f"{'':<13}" + "".join(f"{f'seed {seed}':>15}" for seed in experiments[0].seeds)]
    for experiment in experiments:
        cells = []
        for run in experiment.runs:
            after = run.after_solving()
            cells.append("-" if after is None
                         else f"{after[0]}/{after[1]} {after[2]:.1f}")
        lines.append(
            f"{experiment.spec.tag:<13}" + "".join(f"{cell:>15}" for cell in cells))
    return "\n".join(lines)

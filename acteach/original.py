"""The 2019 runs: the five runs of each of the essay's eight experiments, as the same
records as the book's runs.

The data folder ``acteach/data/original_2019`` holds what the 2019 code logged for
each run (PROVENANCE.md says where it comes from). :func:`load_2019` reads it into
:class:`~acteach.results.ExperimentResults` of :class:`~acteach.record.RunResult`,
so every measure, summary, test, table and plot applies to it unchanged. The 2019 runs
were not seeded; a run's ``seed`` is its index, 0 to 4, in the 2019 run names (``BSHA-A3``
is seed 3).
"""

from __future__ import annotations

import csv
import gzip
import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .errors import ActeachError, UnknownExperimentError
from .record import RunResult
from .results import ExperimentResults
from .experiments import ALIASES, SPECS
from .specs import ExperimentSpec

DATA = Path(__file__).parent / "data" / "original_2019"
RUNS_PER_EXPERIMENT = 5
_NAMES_2019 = {tag: tag for tag in SPECS if tag not in ALIASES.values()} | {
    old: new for old, new in ALIASES.items() if new in SPECS}
"""2019 experiment name -> the book's tag (``BMCSPL-A`` -> ``BMCSP-A``; most names are
the same)."""

_HEADERS = {
    "runs.csv": ["experiment", "run", "experiment_folder", "run_folder", "event_file"],
    "epochs.csv": ["experiment", "run", "epoch", "global_step", "wall_time",
                   "batch_average_return", "actor_loss", "critic_loss"],
    "episodes.csv.gz": ["experiment", "run", "global_step", "wall_time", "return"],
}


class OriginalDataError(ActeachError, ValueError):
    """A 2019 data file is missing, unreadable or inconsistent; the message names the file
    and the line."""


def load_2019(tag: str, directory: Path | None = None) -> ExperimentResults:
    """The five 2019 runs of one experiment (the book's tag or its 2019 name),
    in run order."""
    tag = ALIASES.get(tag, tag)
    if tag not in SPECS:
        raise UnknownExperimentError(f"no 2019 runs of {tag!r}; the 2019 runs are of: "
                                     f"{', '.join(SPECS)}")
    return load_2019_all(directory)[tag]


def load_2019_all(directory: Path | None = None) -> dict[str, ExperimentResults]:
    """All forty 2019 runs, by the book's tag, in the essay's order. Every call returns
    new records."""
    directory = Path(DATA if directory is None else directory).resolve()
    runs = _read(directory, tuple(_stamp(directory / name) for name in _HEADERS))
    return {tag: ExperimentResults(spec, [runs[tag, index].record(spec)
                                          for index in range(RUNS_PER_EXPERIMENT)])
            for tag, spec in SPECS.items()}


@dataclass
class _Run:
    """One 2019 run as read from the files."""

    tag: str
    name: str
    index: int
    epochs: list[tuple[int, float, float, float, float]] = field(default_factory=list)
    """(global_step, wall_time, average return, actor loss, critic loss) per epoch."""
    episodes: list[tuple[float, float]] = field(default_factory=list)
    """(wall_time, return) per finished episode."""

    def record(self, spec: ExperimentSpec) -> RunResult:
        times = ([epoch[1] for epoch in self.epochs]
                 + [episode[0] for episode in self.episodes])
        return RunResult(tag=spec.tag, spec_key=spec.key(), seed=self.index,
                         average_return=[epoch[2] for epoch in self.epochs],
                         actor_loss=[epoch[3] for epoch in self.epochs],
                         critic_loss=[epoch[4] for epoch in self.epochs],
                         env_steps=[epoch[0] for epoch in self.epochs],
                         episode_returns=[episode[1] for episode in self.episodes],
                         diverged_at=None, parameter_hash="",
                         wall_seconds=max(times) - min(times))


def _stamp(path: Path) -> tuple[int, int] | None:
    """A file's size and modification time: a file changed since it was read is
    read again."""
    return (path.stat().st_size, path.stat().st_mtime_ns) if path.exists() else None


@lru_cache(maxsize=4)
def _read(directory: Path, stamps: tuple) -> dict[tuple[str, int], _Run]:
    """Every run of the folder, checked row by row (``stamps`` tell the cache when
    the files change)."""
    runs = _read_runs(directory / "runs.csv")
    _read_epochs(directory / "epochs.csv", runs)
    _read_episodes(directory / "episodes.csv.gz", runs)
    return {(run.tag, run.index): run for run in runs.values()}


def _read_runs(path: Path) -> dict[str, _Run]:
    runs: dict[str, _Run] = {}
    for row in _rows(path):
        tag = _NAMES_2019.get(row["experiment"])
        if tag is None:
            raise row.error(f"unknown experiment {row['experiment']!r}")
        index = row["run"].removeprefix(row["experiment"])
        if (not (index.isdigit() and int(index) < RUNS_PER_EXPERIMENT)
                or row["run"] in runs):
            raise row.error(f"run {row['run']!r} is not a new run {row['experiment']}0 "
                            f"to {row['experiment']}{RUNS_PER_EXPERIMENT - 1}")
        runs[row["run"]] = _Run(tag, row["run"], int(index))
    for tag in SPECS:
        found = sum(run.tag == tag for run in runs.values())
        if found != RUNS_PER_EXPERIMENT:
            raise OriginalDataError(f"{path}: {tag} has {found} runs, expected "
                                    f"{RUNS_PER_EXPERIMENT}")
    return runs


def _read_epochs(path: Path, runs: dict[str, _Run]) -> None:
    for row in _rows(path):
        run = row.run(runs)
        epoch, step = row.number("epoch", int), row.number("global_step", int)
        if epoch != len(run.epochs) + 1:
            raise row.error(f"{run.name} epoch {epoch} follows epoch {len(run.epochs)}")
        if run.epochs and step <= run.epochs[-1][0]:
            raise row.error(f"global_step {step} does not exceed the previous epoch's")
        run.epochs.append(
            (step, row.number("wall_time"), row.episode_return("batch_average_return"),
             row.number("actor_loss"), row.number("critic_loss")))
    for run in runs.values():
        expected = SPECS[run.tag].max_epoch
        if len(run.epochs) != expected:
            raise OriginalDataError(f"{path}: {run.name} has {len(run.epochs)} epochs, "
                                    f"expected {expected}")


def _read_episodes(path: Path, runs: dict[str, _Run]) -> None:
    for row in _rows(path):
        # not kept, but a damaged value means a damaged row
        row.number("global_step", int)
        row.run(runs).episodes.append(
            (row.number("wall_time"), row.episode_return("return")))
    for run in runs.values():
        if not run.episodes:
            raise OriginalDataError(f"{path}: {run.name} has no episode")


@dataclass
class _Row:
    """One row of a data file, which knows where it is to say what is wrong with it."""

    path: Path
    line: int
    cells: dict[str, str]

    def __getitem__(self, name: str) -> str:
        return self.cells[name]

    def error(self, problem: str) -> OriginalDataError:
        return OriginalDataError(f"{self.path}, line {self.line}: {problem}")

    def number(self, name: str, kind: type = float):
        try:
            value = kind(self[name])
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise self.error(f"{name} is {self[name]!r}, not a finite number")
        return value

    def episode_return(self, name: str) -> float:
        """A return of CartPole-v0: between 1 and 200 (every episode lasts at least one
        step, at most 200)."""
        value = self.number(name)
        if not 1.0 <= value <= 200.0:
            raise self.error(f"{name} is {value}, outside CartPole-v0's 1 to 200")
        return value

    def run(self, runs: dict[str, _Run]) -> _Run:
        run = runs.get(self["run"])
        if run is None or _NAMES_2019.get(self["experiment"]) != run.tag:
            raise self.error(f"run {self['experiment']}/{self['run']} is not in runs.csv")
        return run


def _rows(path: Path) -> Iterator[_Row]:
    """The rows of a CSV file (gzip-compressed if its name ends in .gz), its header
    and field counts checked."""
    if not path.exists():
        raise OriginalDataError(f"{path}: missing")
    header = _HEADERS[path.name]
    line = 0
    try:
        with (gzip.open(path, "rt", newline="") if path.suffix == ".gz"
              else open(path, newline="")) as file:
            reader = csv.reader(file)
            if next(reader, None) != header:
                raise OriginalDataError(f"{path}, line 1: the header is not "
                                        f"{','.join(header)}")
            for line, cells in enumerate(reader, start=2):
                if len(cells) != len(header):
                    raise OriginalDataError(f"{path}, line {line}: {len(cells)} fields, "
                                            f"expected {len(header)}")
                yield _Row(path, line, dict(zip(header, cells)))
    except (OSError, EOFError, zlib.error, UnicodeDecodeError, csv.Error) as error:
        raise OriginalDataError(f"{path}, line {line + 1}: cannot be read "
                                f"({error})") from error

"""Is this the environment the book was computed in, and do these runs give the
book's bits?

A run is determined by its spec and its seed on any machine: rerun it there and it
gives the same bits. Whether those bits are the book's depends on the environment:
the book's runs were computed with Python 3.11 and the versions of ``constraints.txt``
(``bash scripts/setup.sh``) on an x86-64 CPU with the math path of :mod:`acteach.cpu`.
Another torch, numpy or gymnasium, another CPU family or another math path may change
the last bits of a sum, and a few hundred updates later the run has drifted elsewhere.

Each notebook asks both questions, in two calls:

* :func:`report_environment` (at the top): is this the pinned environment?
* :func:`compare_with_book` (after training): do these runs have the book's result hashes?

The book's hashes ship with the package (``acteach/data/book_hashes.json``): for every
recorded run, the :meth:`~acteach.record.RunResult.result_hash` of everything it computed,
keyed by the spec's :meth:`~acteach.specs.ExperimentSpec.key` and the seed, so quick
versions, variants and sweeps are recorded as any experiment is, beside the stored
runs themselves (:mod:`acteach.store`). ``scripts/record_results.py`` writes them;
``scripts/check_hashes.py`` trains :func:`check_specs` and compares. A run replayed from
the stored results (``ACTEACH_REPLAY=1``) was not computed here, so it says nothing about
this machine: the comparison counts it apart.
"""

from __future__ import annotations

import platform
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

from . import cpu, settings, store
from .report import seed_ranges
from .results import ExperimentResults
from .experiments import SPECS, VARIANTS
from .specs import ExperimentSpec

CHECK_SEEDS = range(5)
"""Seeds of the cheap subset that ``scripts/check_hashes.py`` trains on
another machine."""

ENVIRONMENT_LABELS = {"python": "Python", "torch": "torch", "numpy": "numpy",
                      "gymnasium": "gymnasium", "machine": "CPU architecture",
                      "aten": "ATen kernels", "blas": "matrix products",
                      "mkl": "MKL branch", "numpy_simd": "numpy kernels"}
"""What makes an environment the pinned one, in the order the report prints it; the last
four are the CPU math path as the libraries report it (:func:`acteach.cpu.math_path`)."""


def check_specs() -> list[ExperimentSpec]:
    """The quick version of every experiment and variant: a few epochs each, every code
    path of the book."""
    return [spec.quick() for spec in (*SPECS.values(), *VARIANTS.values())]


def retraining_sample() -> list[tuple[ExperimentSpec, int]]:
    """The stored runs the test command retrains to prove the stored results are this
    code's (:func:`acteach.store.retraining_sample` for the book's eight experiments
    and its check set)."""
    from .schedule import task_seconds

    return store.retraining_sample({spec.key() for spec in SPECS.values()},
                                   {spec.key() for spec in check_specs()}, CHECK_SEEDS,
                                   lambda spec: task_seconds((spec, [0])))


def current_environment() -> dict[str, str]:
    """This process's values of everything in :data:`ENVIRONMENT_LABELS`."""
    import gymnasium
    import numpy
    import torch

    return {"python": platform.python_version().rsplit(".", 1)[0],
            "torch": torch.__version__, "numpy": numpy.__version__,
            "gymnasium": gymnasium.__version__, "machine": platform.machine(),
            **cpu.math_path()}


def book_record() -> dict:
    """The contents of ``acteach/data/book_hashes.json``: the book's environment and its
    runs' hashes."""
    return store.index()


def environment_differences(here: dict[str, str] | None = None
                            ) -> dict[str, tuple[str, str]]:
    """Per differing item of :data:`ENVIRONMENT_LABELS`: (this environment's value,
    the book's)."""
    here = current_environment() if here is None else here
    book = book_record()["environment"]
    return {name: (here[name], book[name]) for name in ENVIRONMENT_LABELS
            if here[name] != book[name]}


def environment_report(here: dict[str, str] | None = None) -> str:
    """What :func:`report_environment` prints: the same text on every pinned machine."""
    here = current_environment() if here is None else here
    book = book_record()["environment"]
    differences = environment_differences(here)
    if not differences:
        return ("This is the pinned environment, the one the book was computed in:\n"
                f"  Python {book['python']}, torch {book['torch']}, "
                f"numpy {book['numpy']}, gymnasium {book['gymnasium']},\n"
                f"  CPU {book['machine']}; ATen {book['aten']}, {book['blas']},\n"
                f"  MKL {book['mkl']}, numpy {book['numpy_simd']}.\n"
                "Runs here are expected to give the book's numbers bit for bit\n"
                "(compare_with_book says after training whether they did).")
    lines = ["This is not the pinned environment. "
             "Runs here are determined by spec and seed\n"
             "as anywhere, but they may not give the book's bits:",
             f"  {'':<17}{'here':<28}the book"]
    for name, label in ENVIRONMENT_LABELS.items():
        mark = "  <- differs" if name in differences else ""
        lines.append(f"  {label:<17}{here[name]:<28}{book[name]}{mark}")
    lines.append(f"The book's environment: Python {book['python']} "
                 "with the versions of constraints.txt\n"
                 f"(bash scripts/setup.sh) on {book['machine']}.")
    return "\n".join(lines)


def report_environment() -> None:
    """Print whether this is the pinned environment (the second cell of
    every notebook)."""
    print(environment_report())


def _runs(results: object) -> Iterator:
    """Every run in ``results``: a run, an :class:`ExperimentResults`, a dict of them,
    or an iterable of those."""
    if hasattr(results, "result_hash"):
        yield results
    elif isinstance(results, ExperimentResults):
        yield from results.runs
    elif isinstance(results, dict):
        for value in results.values():
            yield from _runs(value)
    elif isinstance(results, Iterable) and not isinstance(results, (str, bytes)):
        for value in results:
            yield from _runs(value)
    else:
        raise TypeError("compare_with_book takes runs, ExperimentResults or collections "
                        f"of them, not {type(results).__name__}")


@dataclass
class HashComparison:
    """The runs of some results sorted by how they compare with the book's hashes."""

    matching: list = field(default_factory=list)
    differing: list = field(default_factory=list)
    unrecorded: list = field(default_factory=list)
    """Runs whose spec and seed the book did not record (nothing to compare with)."""
    replayed: list = field(default_factory=list)
    """Runs taken from the book's stored results, not computed here (nothing to learn from
    comparing them)."""

    @property
    def runs(self) -> int:
        return (len(self.matching) + len(self.differing) + len(self.unrecorded)
                + len(self.replayed))

    def text(self) -> str:
        everything = self.matching + self.differing + self.unrecorded + self.replayed
        experiments = len({run.spec_key for run in everything})
        if self.replayed and len(self.replayed) == self.runs:
            return (f"{_count(self.runs, 'run')} of {_count(experiments, 'experiment')}: "
                    "replayed from the book's stored results "
                    f"({settings.REPLAY}=1), not trained here;\n"
                    f"{settings.REPLAY}=0 trains them and compares them "
                    "with the book's.")
        if not self.differing and not self.unrecorded and not self.replayed:
            return (f"{_count(self.runs, 'run')} of {_count(experiments, 'experiment')}: "
                    "all give the book's results bit for bit "
                    "(their result hashes are the book's).")
        lines = []
        if self.replayed:
            lines.append(f"{len(self.replayed)} of {_count(self.runs, 'run')} replayed "
                         "from the book's stored results, not trained here.")
        if self.differing:
            lines.append(f"{len(self.differing)} of {_count(self.runs, 'run')} "
                         "differ from the book's:")
            lines += [f"  {tag}: seeds {seeds}"
                      for tag, seeds in _by_experiment(self.differing)]
            lines.append("Same spec and seed, other bits: the environment differs from "
                         "the book's (see the report at the top of the notebook)."
                         if environment_differences() else
                         "Same spec and seed, other bits, in the pinned environment: "
                         "a CPU the book was not checked on, or a change to the training "
                         "code since the hashes were recorded.")
        if self.matching:
            lines.append(f"{len(self.matching)} of {_count(self.runs, 'run')} "
                         "give the book's results bit for bit.")
        if self.unrecorded:
            lines.append(f"{len(self.unrecorded)} of {_count(self.runs, 'run')} "
                         "have no recorded hash (the book did not record them):")
            lines += [f"  {tag}: seeds {seeds}"
                      for tag, seeds in _by_experiment(self.unrecorded)]
        return "\n".join(lines)


def compare_hashes(results: object, record: dict | None = None) -> HashComparison:
    """Sort the runs of ``results`` into matching, differing and unrecorded (see
    :func:`compare_with_book`)."""
    recorded = (book_record() if record is None else record)["runs"]
    comparison = HashComparison()
    for run in _runs(results):
        expected = recorded.get(run.spec_key, {}).get("hashes", {}).get(str(run.seed))
        if getattr(run, "replayed", False):
            comparison.replayed.append(run)
        elif expected is None:
            comparison.unrecorded.append(run)
        elif expected == run.result_hash():
            comparison.matching.append(run)
        else:
            comparison.differing.append(run)
    return comparison


def compare_with_book(results: object) -> None:
    """Print whether these runs give the book's results bit for bit (call it
    after training).

    ``results`` is what :func:`acteach.run` or :func:`acteach.run_many` returned,
    a list of such, or single runs.
    """
    print(compare_hashes(results).text())


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


def _by_experiment(runs: list) -> list[tuple[str, str]]:
    """(tag, "0-4, 7") per experiment, in the order the runs came."""
    seeds: dict[str, list[int]] = {}
    for run in runs:
        seeds.setdefault(run.tag, []).append(run.seed)
    return [(tag, seed_ranges(numbers, separator=", ")) for tag, numbers in seeds.items()]


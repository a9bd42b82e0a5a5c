"""Record the book's results: every run the notebooks make, as data in acteach/data (see acteach.store).

Usage (in the pinned environment: .venv from scripts/setup.sh)::

    ACTEACH_CACHE=/tmp/book-cache .venv/bin/python scripts/record_results.py
    .venv/bin/python scripts/record_results.py --no-execute     # record what the cache holds already
    .venv/bin/python scripts/record_results.py --check          # compare the cache with the stored results

Recording first trains the check set of ``scripts/check_hashes.py`` (the quick version of every experiment, a few
seeds), then executes every notebook in memory, in class mode (``ACTEACH_QUICK=1``) and in full, with replay off,
so that the results cache holds every run any notebook makes, sweeps included; the notebook files are not
written. Last, every run in the cache that the current training code computed is stored: its spec's runs in
``acteach/data/results/<key>.json.gz``, and its hash, the file's checksum, the environment and the training code
in ``acteach/data/book_hashes.json``. Both are replaced, so runs of an earlier training code do not linger.
Afterwards ``scripts/execute_notebooks.py`` writes the notebooks' outputs, replaying the stored runs.

``--restamp`` is for a change to the training code that should not change a number (a refactoring): it retrains
what the test command retrains (``acteach.provenance.retraining_sample``), and only if every run is the stored one bit
for bit does it name the new code in the index, so that the stored runs replay again.

``--add`` records runs beside the stored ones instead of replacing them, for runs that a notebook gained without
any change to the training code: it executes nothing, keeps every stored run (the stored results must be this
training code's), and adds what the cache holds, trained before with replay off.

``--check`` (the main job's last step) compares instead: every stored run is taken from the cache, or trained
where the cache lacks it (replay off), and must have its stored result hash. It exits 1 when one differs, and
writes nothing but the cache.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "scripts"))

import execute_notebooks  # noqa: E402  (the executor of the notebooks, beside this script)

from acteach import cache, cpu, provenance, runner, settings, store  # noqa: E402
from acteach.record import RunResult  # noqa: E402
from acteach.specs import ExperimentSpec  # noqa: E402

LOCK = REPO / "constraints.txt"
BOOK_PYTHON = "3.11"


def pinned_problems() -> list[str]:
    """Why this process is not the environment of the lock on the pinned path (empty when it is)."""
    pins = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", LOCK.read_text(encoding="utf-8"), re.M))
    here = provenance.current_environment()
    problems = [f"{name} {here[name]}, the lock pins {pins[name]}"  # torch's "+cu132" names its build, not a release
                for name in ("torch", "numpy", "gymnasium") if here[name].split("+")[0] != pins[name]]
    if here["python"] != BOOK_PYTHON:
        problems.append(f"Python {here['python']}, the book uses {BOOK_PYTHON}")
    if not cpu.has_pinned_path():
        problems.append("a CPU without the pinned math path (Linux x86-64 with AVX2 and FMA)")
    elif not cpu.is_pinned():
        problems.append(f"the CPU math path is {cpu.math_path()}, not the pinned {cpu.PINNED_PATH}")
    return problems


MODES = {"quick": "1", "full": "0"}
"""The notebooks' two modes, as values of ``ACTEACH_QUICK``."""


def execute_all_notebooks(modes: list[str]) -> list[str]:
    """Execute every notebook in each mode, training what it needs; returns the cells that raised. A cell that
    checks the chapter's words against the numbers may fail once the numbers change: the runs after it are still
    trained, and the failure is reported for the text to be rechecked."""
    os.environ[settings.REPLAY] = "0"
    failures = []
    for mode in modes:
        os.environ[settings.QUICK] = MODES[mode]
        for path in sorted(execute_notebooks.NOTEBOOKS.glob("*.ipynb")):
            print(f"executing {path.name} ({mode}), outputs discarded", flush=True)
            notebook = nbformat.read(path, as_version=4)
            execute_notebooks.run(notebook, allow_errors=True)
            failures += [f"{path.name} ({mode}), cell {cell.get('id')}: {output.ename}: {output.evalue}"[:300]
                         for cell in notebook.cells for output in cell.get("outputs", [])
                         if output.output_type == "error"]
    return failures


def cached_runs(directory: Path) -> dict[str, tuple[ExperimentSpec, list[RunResult]]]:
    """Every run of the current training code in the cache, by spec key: (spec, runs in seed order)."""
    version = cache.code_version()
    found: dict[str, tuple[ExperimentSpec, list[RunResult]]] = {}
    for path in sorted(directory.glob(f"*/*-{version}.json")):
        stored = json.loads(path.read_text(encoding="utf-8"))
        spec = ExperimentSpec.from_dict(stored["spec"])
        run = cache.load_cached(spec, stored["seed"], directory)
        if run is None:  # corrupted: load_cached has said so and removed it
            continue
        found.setdefault(spec.key(), (spec, []))[1].append(run)
    for _, runs in found.values():
        runs.sort(key=lambda run: run.seed)
    return found


def with_stored_runs(cached: dict[str, tuple[ExperimentSpec, list[RunResult]]]
                     ) -> dict[str, tuple[ExperimentSpec, list[RunResult]]]:
    """The stored runs, and the cache's beside them (a seed that is both stored and cached keeps the stored run:
    the same training code computed both)."""
    merged = {key: (stored.spec, dict(stored.runs)) for key, stored in store.stored_files().items()}
    for key, (spec, runs) in cached.items():
        by_seed = merged.setdefault(key, (spec, {}))[1]
        for run in runs:
            by_seed.setdefault(run.seed, run)
    return {key: (spec, [by_seed[seed] for seed in sorted(by_seed)]) for key, (spec, by_seed) in merged.items()}


def check() -> int:
    """Retrain (or take from the cache) every stored run and compare it with the stored one; print the verdict."""
    os.environ[settings.REPLAY] = "0"
    record = store.index()
    by_seeds: dict[tuple[int, ...], list[ExperimentSpec]] = {}
    for stored in store.stored_files().values():
        by_seeds.setdefault(tuple(sorted(stored.runs)), []).append(stored.spec)
    differing, equal = [], 0
    for seeds, specs in by_seeds.items():
        for spec in specs:  # one spec per call: a quick version shares its experiment's tag
            for run in runner.run(spec, seeds).runs:
                if run.result_hash() == record["runs"][spec.key()]["hashes"][str(run.seed)]:
                    equal += 1
                else:
                    differing.append(f"{spec.tag} seed {run.seed}")
    print(f"stored results: {equal} runs recomputed bit for bit, {len(differing)} differ (training code "
          f"{cache.code_version()}, stored {record['code_version']})")
    if differing:
        print("  differ: " + ", ".join(differing[:20]) + (" ..." if len(differing) > 20 else ""))
    return 0 if not differing else 1


def restamp() -> int:
    """Retrain the test command's sample; if every run is the stored one, stamp the index with this code."""
    record = store.index()
    # The code is read before the workers start, and again after: an edit made while they train would otherwise
    # be stamped with runs it did not compute.
    version, code = cache.code_version(), cache.training_code()
    runs = runner.retrain(provenance.retraining_sample())
    if (cache.code_version.__wrapped__(), cache.training_code.__wrapped__()) != (version, code):  # read anew
        print("the training code changed while the sample was retraining: run --restamp again", file=sys.stderr)
        return 1
    differing = [f"{spec.tag} seed {run.seed}" for spec, run in runs
                 if run.result_hash() != record["runs"][spec.key()]["hashes"][str(run.seed)]]
    if differing:
        print(f"{len(differing)} of {len(runs)} retrained runs differ ({', '.join(differing[:10])}): this code "
              "computes other numbers; record the results again instead", file=sys.stderr)
        return 1
    store.restamp(version, code)
    print(f"{len(runs)} runs retrained bit for bit; the stored results are now stamped with training code "
          f"{version} (was {record['code_version']})")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-execute", action="store_true",
                        help="do not execute the notebooks; record the check set and what the cache holds")
    parser.add_argument("--modes", default="quick,full", type=lambda text: text.split(","),
                        help="the modes to execute the notebooks in (default: quick,full)")
    parser.add_argument("--check", action="store_true",
                        help="retrain every stored run (or take it from the cache) and compare (the main job)")
    parser.add_argument("--restamp", action="store_true",
                        help="after a change that keeps every number: retrain a sample and stamp the new code")
    parser.add_argument("--add", action="store_true",
                        help="keep the stored runs and add the cache's (the training code unchanged)")
    args = parser.parse_args(argv)
    if args.check:
        return check()
    if args.restamp:
        return restamp()
    unknown = set(args.modes) - set(MODES)
    if unknown:
        parser.error(f"unknown mode {', '.join(sorted(unknown))}; the modes are {', '.join(MODES)}")
    problems = pinned_problems()
    if problems:
        print("record_results: not the pinned environment (" + "; ".join(problems) + "); "
              "record from the .venv of scripts/setup.sh", file=sys.stderr)
        return 1
    execute_notebooks.kernel_environment()
    os.environ[settings.REPLAY] = "0"
    runner.run_many(provenance.check_specs(), provenance.CHECK_SEEDS)
    failures = [] if args.no_execute or args.add else execute_all_notebooks(args.modes)
    cached = cached_runs(settings.cache_dir())
    if args.add:
        if store.index().get("training_code") != cache.training_code():
            print("record_results: the stored results are another training code's; record them all again "
                  "instead of adding to them", file=sys.stderr)
            return 1
        cached = with_stored_runs(cached)
    header = {"environment": provenance.current_environment(), "code_version": cache.code_version(),
              "training_code": cache.training_code()}
    record = store.write(store.data_dir(), dict(cached.values()), header)
    size = sum(path.stat().st_size for path in (store.data_dir() / store.RESULTS_FOLDER).glob("*.json.gz"))
    print(f"acteach/data: {sum(len(entry['hashes']) for entry in record['runs'].values())} runs of "
          f"{len(record['runs'])} specs ({size / 2**20:.1f} MiB), training code {record['code_version']}")
    if failures:
        print(f"{len(failures)} cells raised (recheck what they check, then execute_notebooks.py):", *failures,
              sep="\n  ")
    return 0


if __name__ == "__main__":
    sys.exit(main())

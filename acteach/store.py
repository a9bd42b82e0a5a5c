"""The book's stored results: every run the notebooks show, as computed on the pinned
path, shipped as data.

``acteach/data/book_hashes.json`` is the index: the environment and training code the runs
were computed with, and for every spec (by :meth:`~acteach.specs.ExperimentSpec.key`)
its tag, the result hash of each seed, and the file that holds its runs with that file's
SHA-256. The runs themselves are ``acteach/data/results/<key>.json.gz``, every number
as the run computed it.

Three uses. The test command *replays* the notebooks from them (``ACTEACH_REPLAY=1``:
the runner takes a stored run instead of training it) and retrains at least one
seed of every stored spec to prove that the code still computes them bit for bit;
the main job retrains everything and compares every run with its stored twin
(``scripts/record_results.py --check``); and a reader can replay a full notebook
in seconds anywhere. A stored run is replayed only while the index's training code is
this code (:func:`acteach.cache.training_code`). ``scripts/record_results.py`` writes all
of it.
"""

from __future__ import annotations

import functools
import gzip
import hashlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import ActeachError
from .record import RunResult
from .specs import ExperimentSpec

INDEX_FORMAT = "acteach-book-hashes/2"
RESULTS_FORMAT = "acteach-stored-runs/1"
INDEX_FILE = "book_hashes.json"
RESULTS_FOLDER = "results"
REGENERATE = "scripts/record_results.py"
class StoreError(ActeachError, RuntimeError):
    """The stored results are missing, truncated or altered; the message is one line
    naming the file and the fix."""


def data_dir() -> Path:
    """``acteach/data``, where the index and the stored runs live (in a clone or an
    installed package)."""
    return Path(str(resources.files(__package__).joinpath("data")))


@functools.cache
def index() -> dict:
    """The contents of ``acteach/data/book_hashes.json``."""
    path = data_dir() / INDEX_FILE
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StoreError(f"{path} is missing: regenerate it with {REGENERATE}") from None
    except json.JSONDecodeError as error:
        raise StoreError(f"{path} is not valid JSON ({error.msg}, line {error.lineno}): "
                         f"regenerate it with {REGENERATE}") from None
    if record.get("format") != INDEX_FORMAT:
        raise StoreError(f"{path}: format is {record.get('format')!r}, expected "
                         f"{INDEX_FORMAT!r}: regenerate it with {REGENERATE}")
    return record


def stored_run(spec: ExperimentSpec, seed: int, training_code: str) -> RunResult | None:
    """The stored run of ``spec`` and ``seed``, marked as replayed, or None when none
    is stored or the stored runs come from other training code than ``training_code``
    (:func:`acteach.cache.training_code`: the library versions of the process that
    replays do not matter, the stored runs being the pinned environment's)."""
    record = index()
    entry = record["runs"].get(spec.key())
    if (entry is None or str(seed) not in entry["hashes"]
            or record.get("training_code") != training_code):
        return None
    run = load_file(entry["file"], entry["sha256"]).runs[seed]
    run.replayed = True
    return run


@dataclass(frozen=True)
class StoredRuns:
    """One stored file: a spec and its runs by seed."""

    spec: ExperimentSpec
    runs: dict[int, RunResult]


def stored_files() -> dict[str, StoredRuns]:
    """Every stored file of the index, by spec key, checked against its checksum."""
    return {key: load_file(entry["file"], entry["sha256"])
            for key, entry in index()["runs"].items()}


NUMERIC_FIELDS = ("actor_lr", "critic_lr", "gamma", "max_epoch",
                  "stage_size", "critic_steps")
"""Spec fields that change a run's numbers but not which code computes them: no branch
of the engine reads them."""


def code_settings(spec: ExperimentSpec) -> set[tuple[str, str]]:
    """Every setting of ``spec`` that decides which code runs: each field but
    :data:`NUMERIC_FIELDS`, each quirk."""
    fields = spec.learning_fields()
    quirks = fields.pop("quirks")
    return ({(name, repr(value)) for name, value in fields.items()
             if name not in NUMERIC_FIELDS}
            | {(f"quirks.{name}", repr(value)) for name, value in quirks.items()})


def retraining_sample(experiments: set[str], check_keys: set[str],
                      check_seeds: Iterable[int],
                      seconds: Callable[[ExperimentSpec], float]
                      ) -> list[tuple[ExperimentSpec, int]]:
    """The stored runs whose retraining proves the store is this code's, as
    (spec, seed) pairs.

    * In class mode, every stored spec, at its first stored seed, and the check set
      (``check_keys``) at every seed of ``check_seeds``: every spec's code, through its
      first epochs.
    * In full, at their first stored seed: the experiments (``experiments``: the keys of
      the book's eight), every full spec whose class-mode version is not stored, and then,
      chosen greedily for the most new settings per second of training (``seconds``),
      specs until every setting (:func:`code_settings`) that any stored full spec uses
      is used by one retrained in full. A full spec left out shares each of its settings
      with one retrained in full, and is retrained itself in class mode.
    """
    files = sorted(stored_files().items())
    stored_keys = {key for key, _ in files}
    full = {key: stored.spec for key, stored in files
            if stored.spec != stored.spec.quick()}
    chosen = {key for key, spec in full.items()
              if key in experiments or spec.quick().key() not in stored_keys}
    uncovered = (set().union(*map(code_settings, full.values()))
                 - set().union(set(), *(code_settings(full[key]) for key in chosen)))
    while uncovered:
        key = max((key for key in full if key not in chosen),
                  key=lambda key: (len(code_settings(full[key]) & uncovered)
                                   / seconds(full[key]), key))
        chosen.add(key)
        uncovered -= code_settings(full[key])
    sample = []
    for key, stored in files:
        seeds = sorted(stored.runs)
        if key in check_keys:
            sample += [(stored.spec, seed)
                       for seed in sorted(set(check_seeds) & set(seeds))]
        elif key in chosen or key not in full:
            sample.append((stored.spec, seeds[0]))
    return sample


def restamp(code_version: str, training_code: str) -> None:
    """Name ``code_version`` and ``training_code`` in the index as the code of the stored
    runs (once retraining has shown that this code computes them)."""
    record = dict(index(), code_version=code_version, training_code=training_code)
    (data_dir() / INDEX_FILE).write_text(
        json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    index.cache_clear()


@functools.cache
def load_file(name: str, sha256: str) -> StoredRuns:
    """The spec and runs of one stored file, after checking the file against its checksum
    in the index."""
    path = data_dir() / RESULTS_FOLDER / name
    try:
        packed = path.read_bytes()
    except FileNotFoundError:
        raise StoreError(f"{path} is missing: regenerate it with {REGENERATE}") from None
    if hashlib.sha256(packed).hexdigest() != sha256:
        raise StoreError(f"{path} does not match its checksum in {INDEX_FILE} "
                         f"(truncated or altered): regenerate it with {REGENERATE}")
    stored = json.loads(gzip.decompress(packed))
    if stored.get("format") != RESULTS_FORMAT:
        raise StoreError(f"{path}: format is {stored.get('format')!r}, expected "
                         f"{RESULTS_FORMAT!r}: regenerate it with {REGENERATE}")
    return StoredRuns(ExperimentSpec.from_dict(stored["spec"]),
                      {data["seed"]: RunResult.from_dict(data)
                       for data in stored["runs"]})


def pack(spec: ExperimentSpec, runs: Iterable[RunResult]) -> bytes:
    """One spec's stored file: its runs in seed order, gzip-compressed JSON (Python's
    float repr round-trips every float64 exactly), the same bytes for the same runs."""
    runs = sorted(runs, key=lambda run: run.seed)
    content = {"format": RESULTS_FORMAT, "key": spec.key(), "tag": spec.tag,
               "spec": spec.to_dict(), "runs": [run.to_dict() for run in runs]}
    return gzip.compress(
        json.dumps(content, sort_keys=True, separators=(",", ":")).encode(),
        compresslevel=9, mtime=0)


def write(folder: Path, runs: dict[ExperimentSpec, list[RunResult]],
          header: dict) -> dict:
    """Write every spec's runs into ``folder``/results and the index into ``folder``;
    returns the index."""
    results = folder / RESULTS_FOLDER
    results.mkdir(parents=True, exist_ok=True)
    for old in results.glob("*.json.gz"):
        old.unlink()
    entries = {}
    for spec, spec_runs in sorted(runs.items(), key=lambda item: item[0].key()):
        packed = pack(spec, spec_runs)
        name = f"{spec.key()}.json.gz"
        (results / name).write_bytes(packed)
        entries[spec.key()] = {"tag": spec.tag, "file": name,
                               "sha256": hashlib.sha256(packed).hexdigest(),
                               "hashes": {str(run.seed): run.result_hash()
                                          for run in sorted(spec_runs,
                                                            key=lambda run: run.seed)}}
    record = {"format": INDEX_FORMAT, **header, "runs": entries}
    (folder / INDEX_FILE).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n",
                                     encoding="utf-8")
    index.cache_clear()
    load_file.cache_clear()
    return record

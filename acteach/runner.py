"""Run experiments: several seeds at once on every core, or on a Ray cluster,
with an on-disk cache of finished runs.

Each run trains in a worker process whose environment pins the CPU math path
(see :mod:`acteach.cpu`), so a run is the same bit for bit whichever process,
machine or neighbour it has. :mod:`acteach.schedule` decides which seeds train together
and in what order; :mod:`acteach.cluster` sends the same tasks to Ray. Finished runs are
written to the cache one by one, atomically, as plain JSON: a run killed midway loses only
the seeds that had not finished, and a notebook re-run or a second notebook reuses what
is there.
"""

from __future__ import annotations

import ast
import concurrent.futures
import functools
import hashlib
import json
import multiprocessing
import os
import queue
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from . import cpu, store
from .record import RunResult
from .results import ExperimentResults
from .specs import ExperimentSpec

FORMAT = "acteach-run/1"
BOOK_SEEDS = tuple(range(30))
"""The seeds every conclusion of the book rests on: 30 runs per experiment, enough for
a success rate's 95% interval to be about +-0.17 wide at worst (the reproduction chapter
shows the widths)."""
_TRAINING_MODULES = ("algorithms", "cpu")
"""Where a worker's numbers come from: :func:`acteach.algorithms.train`, on the CPU math
path of :mod:`acteach.cpu`."""


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the code that determines a run's numbers (:func:`training_code`)
    and of the versions of the libraries it uses: what a cached run is filed under."""
    import gymnasium
    import numpy
    import torch

    return _code_digest(f"{torch.__version__} {numpy.__version__} "
                        f"{gymnasium.__version__}")


@functools.lru_cache(maxsize=1)
def training_code() -> str:
    """Hash of the code that determines a run's numbers, and of the pinned math path.

    The code is every module of :data:`_TRAINING_MODULES` and every acteach module
    they import, directly or not, found by reading their import statements; of each,
    what it computes (:func:`computed_code`), not what its docstrings and comments say.
    """
    return _code_digest("")


def _code_digest(versions: str) -> str:
    digest = hashlib.sha256()
    for name in sorted(training_modules()):
        digest.update(
            computed_code((Path(__file__).parent / f"{name}.py").read_bytes()).encode())
    digest.update(versions.encode())
    digest.update(json.dumps(cpu.PINNED_ENVIRONMENT, sort_keys=True).encode())
    return digest.hexdigest()[:12]


def training_modules() -> set[str]:
    """The acteach modules a training worker's numbers depend on:
    :data:`_TRAINING_MODULES` and what they import."""
    package = Path(__file__).parent
    modules, todo = set(), list(_TRAINING_MODULES)
    while todo:
        name = todo.pop()
        if name not in modules:
            modules.add(name)
            for node in ast.walk(ast.parse((package / f"{name}.py").read_bytes())):
                if (isinstance(node, ast.ImportFrom) and node.module
                        and node.module.startswith("acteach.")):
                    todo.append(node.module.removeprefix("acteach."))
                # from .x import y, from . import x
                elif isinstance(node, ast.ImportFrom) and node.level == 1:
                    todo.extend([node.module] if node.module
                                else [alias.name for alias in node.names])
    return modules


def computed_code(source: bytes) -> str:
    """A module's syntax tree without its docstrings (any statement that is only a string)
    and, as in every syntax tree, without comments or layout: editing what the code
    says leaves this unchanged. Written out field by field, leaving out empty fields,
    so that Python 3.11 to 3.13 write the same code alike (their ``ast.dump`` differ,
    and 3.12 added fields that are empty in this code)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            statements = getattr(node, field, None)
            if isinstance(statements, list):
                kept = [statement for statement in statements if not (
                    isinstance(statement, ast.Expr)
                    and isinstance(statement.value, ast.Constant)
                    and isinstance(statement.value.value, str))]
                setattr(node, field, kept or ([ast.Pass()] if statements else []))
    return _written_out(tree)


def _written_out(node: object) -> str:
    if isinstance(node, ast.AST):
        fields = [f"{name}={_written_out(value)}" for name, value in ast.iter_fields(node)
                  if value is not None and value != []]
        return f"{type(node).__name__}({', '.join(fields)})"
    if isinstance(node, list):
        return f"[{', '.join(map(_written_out, node))}]"
    return repr(node)


def cache_dir() -> Path:
    """``$ACTEACH_CACHE``, else ``$XDG_CACHE_HOME/acteach``, else ``~/.cache/acteach``."""
    if os.environ.get("ACTEACH_CACHE"):
        return Path(os.environ["ACTEACH_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "acteach"


def cache_path(spec: ExperimentSpec, seed: int, directory: Path | None = None) -> Path:
    directory = cache_dir() if directory is None else directory
    return directory / spec.tag / f"{spec.key()}-seed{seed}-{code_version()}.json"


def load_cached(spec: ExperimentSpec, seed: int,
                directory: Path | None = None) -> RunResult | None:
    """The cached run, or None when there is none; a corrupted file is reported,
    removed and recomputed."""
    path = cache_path(spec, seed, directory)
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
        if record.get("format") != FORMAT:
            raise ValueError(f"format is {record.get('format')!r}, expected {FORMAT!r}")
        if record.get("checksum") != _checksum(record.get("result")):
            raise ValueError("checksum does not match its contents")
        result = RunResult.from_dict(record["result"])
    except (ValueError, TypeError, KeyError, AttributeError) as error:
        warnings.warn(f"cache file {path} is corrupted ({error}); "
                      f"recomputing {spec.tag} seed {seed}", RuntimeWarning, stacklevel=3)
        path.unlink(missing_ok=True)
        return None
    return result


def cache_run(spec: ExperimentSpec, result: RunResult,
              directory: Path | None = None) -> Path:
    """Write one run to the cache atomically (a temporary file renamed into place)."""
    path = cache_path(spec, result.seed, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = result.to_dict()
    record = {"format": FORMAT, "spec": spec.to_dict(), "seed": result.seed,
              "code_version": code_version(), "result": payload,
              "checksum": _checksum(payload)}
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(record))
    os.replace(temporary, path)
    return path


def _checksum(payload: object) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


RAY_ADDRESS_VARIABLE = "ACTEACH_RAY_ADDRESS"
"""Environment variable: the address of a Ray cluster to train on (what ``--ray`` takes)
instead of this machine."""

TaskCallback = Callable[[ExperimentSpec, list[int], float], None]
"""Called as each task finishes, with its spec, its seeds and the seconds its worker spent
on it."""


def run(spec: ExperimentSpec, seeds: Iterable[int] = BOOK_SEEDS, *,
        use_cache: bool = True, workers: int | None = None, progress: bool | None = None,
        ray_address: str | None = None) -> ExperimentResults:
    """Train ``spec`` once per seed (or load the runs from the cache) and return them
    in seed order."""
    return run_many([spec], seeds, use_cache=use_cache, workers=workers,
                    progress=progress, ray_address=ray_address)[spec.tag]


def run_many(specs: Sequence[ExperimentSpec], seeds: Iterable[int] = BOOK_SEEDS, *,
             use_cache: bool = True, workers: int | None = None,
             progress: bool | None = None, ray_address: str | None = None,
             on_task: TaskCallback | None = None) -> dict[str, ExperimentResults]:
    """:func:`run` for several experiments at once, sharing the workers and one
    progress bar.

    Runs train on this machine's cores (``workers`` processes, by default one per core
    this process may use: :func:`usable_cores`),
    or on the Ray cluster at ``ray_address`` (default ``$ACTEACH_RAY_ADDRESS``; see
    :mod:`acteach.cluster`). Either way each run is cached as soon as its task finishes.
    With ``ACTEACH_REPLAY=1``, a run the cache lacks and the book stores is taken from
    the book's stored results (:mod:`acteach.store`) instead of trained.
    """
    seeds = check_seeds(seeds)
    if len({spec.tag for spec in specs}) != len(specs):
        raise ValueError("specs must have distinct tags")
    found: dict[tuple[str, int], RunResult] = {}
    todo: list[tuple[ExperimentSpec, int]] = []
    replay = use_cache and store.replay_enabled()
    for spec in specs:
        for seed in seeds:
            cached = load_cached(spec, seed) if use_cache else None
            if cached is None and replay:
                cached = store.stored_run(spec, seed, training_code())
            if cached is None:
                todo.append((spec, seed))
            else:
                found[spec.tag, seed] = cached
    if todo:
        address = ray_address or os.environ.get(RAY_ADDRESS_VARIABLE) or None
        for spec, results, seconds in _train_all(todo, workers, progress, address):
            for result in results:
                found[spec.tag, result.seed] = result
                if use_cache:
                    cache_run(spec, result)
            if on_task is not None:
                on_task(spec, [result.seed for result in results], seconds)
    return {spec.tag: ExperimentResults(spec, [found[spec.tag, seed] for seed in seeds])
            for spec in specs}


def retrain(todo: Sequence[tuple[ExperimentSpec, int]], *, workers: int | None = None,
            progress: bool | None = None, on_task: TaskCallback | None = None
            ) -> list[tuple[ExperimentSpec, RunResult]]:
    """Train each (spec, seed) of ``todo`` from scratch on this machine, all in one pool
    of workers, without the cache or the stored results: what a check of stored runs
    needs. Specs may share a tag (an experiment and its quick version); the runs come back
    in the order of ``todo``."""
    found = {}
    for spec, results, seconds in _train_all(list(todo), workers, progress, None):
        for result in results:
            found[spec.key(), result.seed] = result
        if on_task is not None:
            on_task(spec, [result.seed for result in results], seconds)
    return [(spec, found[spec.key(), seed]) for spec, seed in todo]


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the system has one
    (a container or ``taskset`` may allow fewer than the machine has), else the
    machine's count."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def check_seeds(seeds: Iterable[int]) -> list[int]:
    """The seeds as a list; ``ValueError`` unless they are at least one
    non-negative integer, each named once (a seed named twice would train and store
    one run twice)."""
    seeds = list(seeds)
    if not seeds:
        raise ValueError("seeds must name at least one seed")
    for seed in seeds:
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seeds must be non-negative integers, got {seed!r}")
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated:
        raise ValueError(f"seeds must be distinct, got {', '.join(map(str, repeated))} "
                         "more than once")
    return seeds


def _train_all(todo: list[tuple[ExperimentSpec, int]], workers: int | None,
               progress: bool | None, address: str | None):
    """Yield (spec, runs, worker seconds) as tasks finish, on the Ray cluster
    at ``address`` or, without one, in pinned worker processes here. A failed task does
    not stop the others; the first failure is raised at the end."""
    from .progress import progress_bar

    tags = list(dict.fromkeys(spec.tag for spec, _ in todo))
    bar = progress_bar(total=sum(spec.max_epoch for spec, _ in todo), enabled=progress,
                       unit="epoch",
                       desc=", ".join(tags) if len(tags) <= 3 else f"{len(tags)} specs")
    try:
        if address:
            from .cluster import train_on_cluster

            yield from train_on_cluster(todo, address, bar)
        else:
            yield from _train_here(todo, workers or usable_cores(), bar)
    finally:
        bar.close()


def _train_here(todo: list[tuple[ExperimentSpec, int]], workers: int, bar):
    from .schedule import plan

    tasks = plan(todo, workers)
    context = multiprocessing.get_context("spawn")
    epochs_done = context.Queue()
    stop = threading.Event()
    listener = threading.Thread(target=_forward_progress,
                                args=(epochs_done, bar, stop), daemon=True)
    listener.start()
    try:
        with cpu.pinned_environment(), concurrent.futures.ProcessPoolExecutor(
                min(workers, len(tasks)), mp_context=context, initializer=_start_worker,
                initargs=(epochs_done,)) as pool:
            futures = {pool.submit(_train_in_worker, spec, seeds): spec
                       for spec, seeds in tasks}
            failure = None
            for future in concurrent.futures.as_completed(futures):
                try:
                    results, seconds = future.result()
                # keep the other runs; report the first failure at the end
                except Exception as error:
                    failure = failure or error
                    continue
                yield futures[future], results, seconds
            if failure is not None:
                raise failure
    finally:
        stop.set()
        listener.join()


_worker_queue = None
_parent = None


def _start_worker(epochs_done) -> None:
    global _worker_queue, _parent
    _worker_queue, _parent = epochs_done, os.getppid()
    cpu.check_pinned()


def _epoch_done(epochs: int) -> None:
    """Report progress; a worker whose parent was killed stops instead of training
    for nobody."""
    if os.getppid() != _parent:
        os._exit(1)
    _worker_queue.put(epochs)


def _train_in_worker(spec: ExperimentSpec,
                     seeds: list[int]) -> tuple[list[RunResult], float]:
    from .algorithms import train

    start = time.perf_counter()
    results = train(spec, seeds, on_epoch=_epoch_done)
    return results, time.perf_counter() - start


def _forward_progress(epochs_done, bar, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            bar.update(epochs_done.get(timeout=0.1))
        except queue.Empty:
            continue

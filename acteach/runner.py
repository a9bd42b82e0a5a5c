"""Run experiments: several seeds at once on every core, or on a Ray cluster.

Each run trains in a worker process whose environment pins the CPU math path
(see :mod:`acteach.cpu`), so a run is the same bit for bit whichever process,
machine or neighbour it has. :mod:`acteach.schedule` decides which seeds train together
and in what order; :mod:`acteach.cluster` sends the same tasks to Ray. Each finished run
is written to the cache of :mod:`acteach.cache` as soon as its task ends, so a run killed
midway loses only the seeds that had not finished.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import queue
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence

from . import cpu, settings, store
from .cache import cache_run, load_cached, training_code
from .errors import SpecError
from .record import RunResult
from .results import ExperimentResults
from .specs import ExperimentSpec

BOOK_SEEDS = tuple(range(30))
"""The seeds every conclusion of the book rests on: 30 runs per experiment, enough for
a success rate's 95% interval to be about +-0.17 wide at worst (the reproduction chapter
shows the widths)."""

TaskCallback = Callable[[ExperimentSpec, list[int], float], None]
"""Called as each task finishes, with its spec, its seeds and the seconds its worker spent
on it."""


def run(spec: ExperimentSpec, seeds: Iterable[int] = BOOK_SEEDS, *,
        use_cache: bool = True, workers: int | None = None, progress: bool | None = None,
        ray_address: str | None = None) -> ExperimentResults:
    """Train ``spec`` once per seed (or load the runs from the cache) and return them
    in seed order. With ``use_cache=False`` every run trains again, and the new runs
    replace the cached ones."""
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
        raise SpecError("specs must have distinct tags")
    found: dict[tuple[str, int], RunResult] = {}
    todo: list[tuple[ExperimentSpec, int]] = []
    for spec in specs:
        for seed in seeds:
            cached = finished_run(spec, seed) if use_cache else None
            if cached is None:
                todo.append((spec, seed))
            else:
                found[spec.tag, seed] = cached
    if todo:
        address = ray_address or settings.ray_address()
        for spec, results, seconds in _train_all(todo, workers, progress, address):
            for result in results:
                found[spec.tag, result.seed] = result
                _keep(spec, result)
            if on_task is not None:
                on_task(spec, [result.seed for result in results], seconds)
    return {spec.tag: ExperimentResults(spec, [found[spec.tag, seed] for seed in seeds])
            for spec in specs}


def finished_run(spec: ExperimentSpec, seed: int) -> RunResult | None:
    """The run of ``spec`` and ``seed`` that needs no training: the cached one, else, with
    ``ACTEACH_REPLAY=1``, the book's stored one; None when there is neither."""
    found = load_cached(spec, seed)
    if found is None and settings.replay():
        found = store.stored_run(spec, seed, training_code())
    return found


def _keep(spec: ExperimentSpec, result: RunResult) -> None:
    """Cache a finished run; a cache that cannot be written costs the next request its
    reuse, not this request its run."""
    try:
        cache_run(spec, result)
    except OSError as error:
        warnings.warn(f"{spec.tag} seed {result.seed} is not cached ({error})",
                      RuntimeWarning, stacklevel=4)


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
    """The seeds as a list; :class:`~acteach.errors.SpecError` (a ``ValueError``) unless
    they are at least one non-negative integer, each named once (a seed named twice
    would train and store one run twice)."""
    seeds = list(seeds)
    if not seeds:
        raise SpecError("seeds must name at least one seed")
    for seed in seeds:
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise SpecError(f"seeds must be non-negative integers, got {seed!r}")
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated:
        raise SpecError(f"seeds must be distinct, got {', '.join(map(str, repeated))} "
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
    """Move the workers' epochs onto the bar until told to stop and the queue is empty:
    the epochs reported just before the last task ended still count."""
    while True:
        try:
            bar.update(epochs_done.get(timeout=0.1))
        except queue.Empty:
            if stop.is_set():
                return

"""Training on a Ray cluster (https://docs.ray.io): the same tasks as the local workers,
on the cluster's cores.

Ray is an optional extra (``pip install -e '.[ray]'``). Every Ray worker starts with
the pinned CPU environment of :mod:`acteach.cpu` (a ``runtime_env``) and with this copy
of the package, checks that it computes on the pinned path, and reports the version of its
training code and libraries: runs computed with anything else than what this machine would
compute are refused, not cached. Finished runs come back one task at a time and are cached
at once, so a cluster that fails loses only the tasks it was running.
"""

from __future__ import annotations

import logging
import socket
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from .errors import ActeachError
from . import cpu
from .cache import code_version
from .record import RunResult
from .specs import ExperimentSpec

CONNECT_SECONDS = 5.0
"""How long to wait for the cluster's port to answer before giving up."""


class ClusterError(ActeachError, RuntimeError):
    """Training on Ray was asked for but cannot happen; the message is one line that says
    how to fix it."""


def train_on_cluster(todo: Sequence[tuple[ExperimentSpec, int]], address: str,
                     bar) -> Iterator[tuple[ExperimentSpec, list[RunResult], float]]:
    """Yield (spec, runs, worker seconds) task by task as the cluster at ``address``
    finishes them."""
    from .schedule import plan

    ray = _import_ray(address)
    connected = _connect(ray, address)
    try:
        # also when the caller's own session is used
        pinned = {"env_vars": dict(cpu.PINNED_ENVIRONMENT)}
        train_task = ray.remote(num_cpus=1, max_retries=0,
                                runtime_env=pinned)(_train_task)
        expected = code_version()
        cores = max(1, int(ray.cluster_resources().get("CPU", 1)))
        waiting = plan(todo, cores)
        running: dict = {}
        failure = None
        while waiting or running:
            # Submitting one task per free core keeps the longest-first order, which Ray's
            # queue does not promise.
            while waiting and len(running) < cores:
                spec, seeds = waiting.pop(0)
                running[train_task.remote(spec, seeds)] = spec
            try:
                (done,), _ = ray.wait(list(running), num_returns=1)
                spec = running.pop(done)
                version, results, seconds = ray.get(done)
            # this task failed: keep the others, report it at the end
            except ray.exceptions.RayTaskError as error:
                failure = failure or error.as_instanceof_cause()
                continue
            except ray.exceptions.RayError as error:
                raise ClusterError(f"the Ray cluster at {address} failed "
                                   f"({_first_sentence(error)}); the runs that finished "
                                   "are cached, run the same command again to train "
                                   "the rest") from None
            if version != expected:
                raise ClusterError(f"the Ray workers at {address} compute with other "
                                   f"code or libraries (code version {version}, here "
                                   f"{expected}): install this version of acteach and "
                                   "constraints.txt on every node")
            bar.update(spec.max_epoch * len(results))
            yield spec, results, seconds
        if failure is not None:
            raise failure
    finally:
        if connected:
            ray.shutdown()


def _train_task(spec: ExperimentSpec, seeds: list[int]
                ) -> tuple[str, list[RunResult], float]:
    """What a Ray worker runs: the task, on the pinned path, with the code version it was
    computed with."""
    from .algorithms import train

    cpu.check_pinned()
    start = time.perf_counter()
    results = train(spec, seeds)
    return code_version(), results, time.perf_counter() - start


def _import_ray(address: str):
    try:
        import ray
    except ImportError:
        raise ClusterError(f"training on the Ray cluster at {address} needs Ray: "
                           "pip install -e '.[ray]' (or leave out --ray and unset "
                           "ACTEACH_RAY_ADDRESS to train on this machine)") from None
    return ray


def _connect(ray, address: str) -> bool:
    """Connect to the cluster unless this process already is; returns whether
    it connected."""
    if ray.is_initialized():
        return False
    if address not in ("auto", "local"):
        host, _, port = address.removeprefix("ray://").rpartition(":")
        try:
            socket.create_connection((host, int(port)), timeout=CONNECT_SECONDS).close()
        except ValueError:
            raise ClusterError("a Ray address is HOST:PORT, ray://HOST:PORT or auto, "
                               f"got {address!r}") from None
        except OSError as error:
            raise ClusterError(f"no Ray cluster answers at {address} "
                               f"({error.strerror or error}): start one with "
                               "`ray start --head`, or correct --ray / "
                               "ACTEACH_RAY_ADDRESS") from None
    # The job ships this package to every worker (Ray uploads it once), so the workers run
    # this code.
    job = {"env_vars": dict(cpu.PINNED_ENVIRONMENT),
           "py_modules": [str(Path(__file__).parent)]}
    try:
        ray.init(address=address, runtime_env=job, logging_level=logging.ERROR,
                 log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise ClusterError(f"cannot connect to the Ray cluster at {address}: "
                           f"{_first_sentence(error)}") from None
    return True


def _first_sentence(error: BaseException) -> str:
    """Ray's messages run over several lines and sentences; the first says
    what happened."""
    line = (str(error).strip().splitlines() or [type(error).__name__])[0]
    return line.split(". ")[0].rstrip(".")

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acteach import runner
from acteach.algorithms import lane_groups
from acteach.cache import load_cached
from acteach.runner import BOOK_SEEDS, run, run_many
from acteach.schedule import makespan, plan, task_seconds
from acteach.experiments import SPECS, get_spec

QUICK = get_spec("OSPL-A").replace(max_epoch=2, stage_size=5)


def test_a_run_is_the_same_whichever_neighbours_and_workers_it_has(cache):
    alone = run(QUICK, seeds=[2], use_cache=False, workers=1).runs[0]
    together = run(QUICK, seeds=[0, 1, 2, 3], use_cache=False, workers=2).runs[2]
    reordered = run(QUICK, seeds=[2, 0], use_cache=False, workers=1).runs[0]
    assert alone.result_hash() == together.result_hash() == reordered.result_hash()


def test_several_experiments_share_one_call_and_a_diverging_one_does_not_stop_the_others(cache):
    diverging = get_spec("BBSPL-A").replace(max_epoch=4, batch_size=200, actor_lr=1e30, critic_lr=1e30)
    results = run_many([QUICK, diverging], seeds=[0, 1])
    assert [run.diverged_at for run in results["BBSPL-A"].runs] != [None, None]
    assert all(run.diverged_at is None and run.epochs == 2 for run in results["OSPL-A"].runs)


def test_bad_seeds_are_rejected(cache):
    with pytest.raises(ValueError, match="non-negative integers"):
        run(QUICK, seeds=[-1])
    with pytest.raises(ValueError, match="at least one seed"):
        run(QUICK, seeds=[])
    with pytest.raises(ValueError, match="seeds must be distinct, got 0, 3 more than once"):
        run(QUICK, seeds=[3, 0, 1, 0, 3])
    assert not cache.exists()


def test_workers_default_to_the_cores_this_process_may_use(monkeypatch):
    monkeypatch.setattr(runner.os, "sched_getaffinity", lambda pid: {3}, raising=False)
    monkeypatch.setattr(runner.os, "cpu_count", lambda: 64)
    assert runner.usable_cores() == 1
    monkeypatch.delattr(runner.os, "sched_getaffinity")
    assert runner.usable_cores() == 64


def quick_cli(cache, *arguments, progress=False, **popen_options):
    """``python -m acteach run ARGUMENTS`` in quick mode (ACTEACH_QUICK=1: a few short epochs per spec), with its
    progress bar on stderr when ``progress``."""
    env = dict(os.environ, ACTEACH_CACHE=str(cache), ACTEACH_QUICK="1", ACTEACH_PROGRESS="1" if progress else "0")
    return subprocess.Popen([sys.executable, "-m", "acteach", "run", *arguments], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE if progress else subprocess.DEVNULL, **popen_options)


@pytest.mark.slow
def test_a_killed_run_keeps_the_runs_that_finished(cache):
    # One worker trains the two experiments one after the other (30 seeds each, about a second or more apiece).
    process = quick_cli(cache, "OSHA-A", "BSHA-A", "--workers", "1", start_new_session=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list(cache.rglob("*.json")):
        time.sleep(0.05)
    time.sleep(0.3)  # the parent stores the rest of the finished experiment's runs; the other one is still training
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    stored = [load_cached(get_spec(tag).quick(), seed) is not None for tag in ("OSHA-A", "BSHA-A")
              for seed in BOOK_SEEDS]
    assert any(stored), "no run finished before the kill"
    assert not all(stored), "every run finished before the kill; the test proves nothing"
    assert not [path for path in cache.rglob("*") if path.is_file() and path.suffix != ".json"]


def training_has_begun(process: subprocess.Popen, deadline: float) -> bool:
    """Read the progress bar on the process's stderr until it counts a finished epoch."""
    shown = b""
    while time.monotonic() < deadline and not re.search(rb"\|\s*[1-9][0-9]*/[0-9]+", shown):
        if select.select([process.stderr], [], [], 0.1)[0]:
            chunk = os.read(process.stderr.fileno(), 4096)
            if not chunk:
                return False
            shown += chunk
    return time.monotonic() < deadline


@pytest.mark.slow
def test_workers_of_a_killed_run_stop(cache):
    process = quick_cli(cache, "OSHA-A", "--seeds", "0", "1", "2", "3", "4", "--workers", "1", progress=True)
    assert training_has_begun(process, time.monotonic() + 180), "the worker never finished an epoch"
    children = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True, text=True).stdout.split()
    process.kill()
    process.wait()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and any(Path(f"/proc/{pid}").exists() for pid in children):
        time.sleep(0.2)
    assert children and not any(Path(f"/proc/{pid}").exists() for pid in children)


def test_a_plan_trains_every_run_once_longest_first():
    todo = [(spec, seed) for spec in SPECS.values() for seed in BOOK_SEEDS]
    tasks = plan(todo, workers=2)
    assert sorted((spec.tag, seed) for spec, seeds in tasks for seed in seeds) == sorted(
        (spec.tag, seed) for spec, seed in todo)
    costs = [task_seconds(task) for task in tasks]
    assert costs == sorted(costs, reverse=True)
    for spec in SPECS.values():  # a batch spec's seeds in the groups its worker would train one after the other
        groups = [seeds for task_spec, seeds in tasks if task_spec.tag == spec.tag]
        assert groups == (lane_groups(spec, BOOK_SEEDS) if spec.algorithm == "batch" else [list(BOOK_SEEDS)])


def test_the_book_reproduction_is_planned_to_finish_near_its_floor():
    todo = [(spec, seed) for spec in SPECS.values() for seed in BOOK_SEEDS]
    tasks = plan(todo, workers=2)
    floor = sum(map(task_seconds, tasks)) / 2
    assert makespan(tasks, 2) < 1.05 * floor


def test_an_online_spec_alone_is_split_across_the_workers_when_that_finishes_sooner():
    tasks = plan([(QUICK, seed) for seed in range(8)], workers=2)
    assert sorted(len(seeds) for _, seeds in tasks) == [4, 4]
    assert plan([(QUICK, seed) for seed in range(8)], workers=1) == [(QUICK, list(range(8)))]
    assert [len(seeds) for _, seeds in plan([(QUICK, 0), (QUICK, 1), (QUICK, 2)], workers=2)] == [3]


def test_finished_tasks_are_reported_with_their_seeds_and_seconds(cache):
    reported = []
    run_many([QUICK], seeds=[0, 1, 2, 3], workers=2, on_task=lambda *task: reported.append(task))
    assert sorted(seed for _, seeds, _ in reported for seed in seeds) == [0, 1, 2, 3]
    assert all(spec == QUICK and seconds > 0 for spec, _, seconds in reported)
    run_many([QUICK], seeds=[0, 1, 2, 3], on_task=lambda *task: reported.append(task))  # all cached: no task
    assert len(reported) == 2


def test_the_progress_forwarder_counts_every_epoch_reported_before_it_stops():
    import queue
    import threading

    class Bar:
        total = 0

        def update(self, epochs):
            self.total += epochs

    reported, stop, bar = queue.Queue(), threading.Event(), Bar()
    for epochs in (3, 4, 5):
        reported.put(epochs)
    stop.set()  # told to stop with epochs still queued: it drains them first
    runner._forward_progress(reported, bar, stop)
    assert bar.total == 12

"""Scheduling: which seeds train together in one worker, and which tasks start first.

A *task* is a spec and some of its seeds, trained side by side in one process (see
:mod:`acteach.lanes`). Its cost has two parts. Work done once per step or update,
whatever the number of lanes: dispatching each tensor operation, stepping the CartPoles
as arrays. And work every lane adds: the arithmetic on its own rows. Batch critic fitting
multiplies thousands of rows per lane, so its cost grows with the lanes (FLOP-bound);
an online update works on a chunk of a few rows, so its cost is mostly dispatch,
shared by all lanes (dispatch-bound).

So the seeds of an online spec should stay together, while those of a batch spec cost
the same in any grouping: its worker trains them in groups that fit the cache anyway
(:func:`acteach.algorithms.lane_groups`), and each of those groups becomes a task of its
own. Tasks start longest first (the longest-processing-time rule), so short tasks fill
the workers' last minutes and all workers finish together; an online spec is split only
while it alone would finish last. None of this changes a run's numbers: a run computes
the same bits in any group of lanes.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence

from .specs import ExperimentSpec

Task = tuple[ExperimentSpec, list[int]]

# Seconds on one core of the 2-core x86-64 machine of the speed figures, fitted to the
# eight experiments' 5-seed worker-seconds and to five sweep points of 5 to 30 seeds:
# within 35% of each. Only the order and the splits they give matter.
STEP = 30e-6
"""Stepping every lane's CartPoles once and choosing their actions: shared by
the lanes."""
PASS = 270e-6
"""Dispatching one forward and backward pass of the network over a block: shared
by the lanes."""
ENV = 3.3e-6
"""One environment step of one lane, and its row's bookkeeping."""
MAC = 63e-12
"""One multiply-add of a forward or backward pass, per row and lane."""
EPISODE = 100
"""Steps per episode of a typical online run (episodes grow from about 20 to 200 while
it learns)."""


def plan(todo: Sequence[tuple[ExperimentSpec, int]], workers: int) -> list[Task]:
    """The tasks that train the runs of ``todo`` on ``workers`` workers, in the order they
    should start."""
    from .algorithms import lane_groups
    from .lanes import MIN_LANES

    seeds: dict[tuple[str, str], Task] = {}
    for spec, seed in todo:  # a quick version shares its experiment's tag, not its key
        seeds.setdefault((spec.tag, spec.key()), (spec, []))[1].append(seed)
    tasks = [(spec, group) for spec, spec_seeds in seeds.values()
             for group in lane_groups(spec, spec_seeds)]
    tasks.sort(key=task_seconds, reverse=True)
    while True:
        spec, longest = tasks[0]
        # smaller halves would each train beside spare lanes
        if len(longest) < 2 * MIN_LANES:
            return tasks
        middle = len(longest) // 2
        split = sorted([(spec, longest[:middle]), (spec, longest[middle:]), *tasks[1:]],
                       key=task_seconds, reverse=True)
        if makespan(split, workers) >= makespan(tasks, workers):
            return tasks
        tasks = split


def makespan(tasks: Sequence[Task], workers: int) -> float:
    """Estimated seconds until the last worker finishes, each task starting, in the given
    order, on the first worker to be free."""
    finish = [0.0] * max(1, workers)
    for task in tasks:
        heapq.heappush(finish, heapq.heappop(finish) + task_seconds(task))
    return max(finish)


def task_seconds(task: Task) -> float:
    """Rough seconds for one worker to train the task's seeds side by side."""
    from .lanes import MIN_LANES

    spec, seeds = task
    shared, per_lane = costs(spec)
    # fewer seeds train beside spare lanes
    return shared + per_lane * max(MIN_LANES, len(seeds))


def costs(spec: ExperimentSpec) -> tuple[float, float]:
    """Rough seconds of a run of ``spec``: the part its task pays once, whatever its
    lanes, and each lane's part."""
    from .collection import parallel_episodes

    actor, critic = _multiply_adds(spec)
    refreshing = spec.quirks.refresh_targets and spec.target == "bootstrap"
    # One actor step, then critic steps (forward and backward: 3 products per layer),
    # each after a forward pass that recomputes the targets when they are refreshed; V(s)
    # and V(s') first.
    passes = 2 + spec.critic_steps * (2 if refreshing else 1)
    macs = 3 * actor + 2 * critic + spec.critic_steps * (4 if refreshing else 3) * critic
    if spec.algorithm == "batch":
        shared = (spec.batch_size / parallel_episodes(spec.batch_size) * STEP
                  + passes * PASS)
        return (spec.max_epoch * shared,
                spec.max_epoch * spec.batch_size * (ENV + macs * MAC))
    rows = min(spec.batch_size, EPISODE)
    chunks = spec.max_epoch * spec.stage_size * -(-EPISODE // rows)
    return chunks * (rows * STEP + passes * PASS), chunks * rows * (ENV + macs * MAC)


def _multiply_adds(spec: ExperimentSpec) -> tuple[int, int]:
    """Multiply-adds of one row through the actor and through the critic (4 observations
    in, 2 logits, 1 value): a shared network's critic goes through the same hidden layers
    as its actor, a split one's through its own."""
    sizes = [4, *spec.hidden]
    body = sum(a * b for a, b in zip(sizes, sizes[1:]))
    return body + 2 * spec.hidden[-1], body + spec.hidden[-1]

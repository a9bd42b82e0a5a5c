"""The runs of one spec training side by side, one *lane* each, behind one object.

Every tensor of the agent has a leading lane axis (see :mod:`acteach.networks`), so one
operation does the arithmetic of every run. :class:`Lanes` keeps what belongs to each
lane: its seed, its share of the agent and of the player's CartPoles, the epoch being
logged and the run's log. Lanes never mix: lane i's numbers depend on lane i's data alone,
so a run computes the same bits whichever runs share its process.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from .collection import Episode, Player, Block, collect_batches
from .envs import ACTION_COUNT, OBSERVATION_SIZE, network_seed
from .networks import ActorCritic, Adam, actor_optimizer, critic_optimizer
from .record import RunLog, RunResult
from .specs import ExperimentSpec

EpochCallback = Callable[[int], None]

MIN_LANES = 2
"""No run trains on a lane alone: a batch of one matrix takes another path through the
BLAS library than a batch of several, and a run must compute the same bits alone or
beside others. A single seed trains beside a spare lane that runs it again, and the last
run still learning keeps a finished lane beside it."""


def make_agent(spec: ExperimentSpec,
               seeds: Sequence[int]) -> tuple[ActorCritic, Adam, Adam]:
    """Networks initialised from each run's seed (lane i from ``seeds[i]``), and the
    actor's and the critic's Adam (2019 behaviour: see the appendix
    *What the 2019 code did*)."""
    net = ActorCritic(spec, OBSERVATION_SIZE, ACTION_COUNT,
                      [network_seed(seed) for seed in seeds])
    return net, actor_optimizer(net, spec), critic_optimizer(net, spec)


def keep_lanes(spec: ExperimentSpec, net: ActorCritic, actor_opt: Adam, critic_opt: Adam,
               lanes: Sequence[int],
               seeds: Sequence[int]) -> tuple[ActorCritic, Adam, Adam]:
    """The agent of the lanes ``lanes`` only (indices; their runs' seeds are ``seeds``):
    their parameters and both optimisers' state, unchanged. Every kept lane then goes
    on bit for bit as before."""
    kept, kept_actor, kept_critic = make_agent(spec, seeds)
    kept.parameters.copy_(net.select_lanes(net.parameters, lanes))
    for old, new, part, kept_part in (
            (actor_opt, kept_actor, net.actor_slice, kept.actor_slice),
            (critic_opt, kept_critic, net.critic_slice, kept.critic_slice)):
        for moment in ("m", "v"):
            whole = torch.zeros_like(net.parameters)
            whole[part] = getattr(old, moment)
            getattr(new, moment).copy_(net.select_lanes(whole, lanes)[kept_part])
        new.steps = old.steps
    return kept, kept_actor, kept_critic


class Lanes:
    """One spec's runs, one per seed, trained together: the agent, the player and each
    run's log.

    There are always at least :data:`MIN_LANES` lanes: a single seed is trained beside a
    spare lane that runs it again. A run that has finished gives up its lane (a finished
    lane stays beside a last runner, for the same reason), so the runs still learning no
    longer carry it.
    """

    def __init__(self, spec: ExperimentSpec, seeds: Sequence[int], slots: int,
                 on_epoch: EpochCallback | None = None) -> None:
        seeds = list(seeds)
        if not seeds:
            raise ValueError("seeds must name at least one seed")
        self.spec = spec
        self.seeds = seeds if len(seeds) >= MIN_LANES else seeds * MIN_LANES
        """The seed of each lane's run."""
        self.net, self.actor_opt, self.critic_opt = make_agent(spec, self.seeds)
        self.player = Player(spec, len(self.seeds), slots)
        self.logs = [RunLog(spec, seed, on_epoch if lane < len(seeds) else None)
                     for lane, seed in enumerate(self.seeds)]
        self._results = self.logs[:len(seeds)]
        count = len(self.seeds)
        self._running = np.ones(count, dtype=bool)
        # batch: episodes played so far
        self._played = np.zeros(count, dtype=np.int64)
        # online: where the lane's current chunk starts
        self._chunk_starts = np.zeros(count, dtype=np.int64)
        # The epoch being logged: its episodes' returns and steps, and the sum and count
        # of its update losses.
        self._returns: list[list[float]] = [[] for _ in range(count)]
        self._steps = np.zeros(count, dtype=np.int64)
        self._loss_sums = np.zeros((count, 2))
        self._updates = np.zeros(count, dtype=np.int64)

    @property
    def agent(self) -> tuple[ActorCritic, Adam, Adam]:
        """The network and the actor's and critic's optimisers, every lane's at once."""
        return self.net, self.actor_opt, self.critic_opt

    @property
    def running(self) -> bool:
        """Whether any run is still going."""
        return bool(self._running.any())

    def results(self) -> list[RunResult]:
        """The finished runs, one per seed, in the order of the seeds."""
        return [log.result() for log in self._results]

    def collect_batch(self) -> tuple[Block, list[list[Episode]]]:
        """Batch agent: each lane's next batch of whole episodes, played with its
        current policy."""
        return collect_batches(self.net, self.player, self.spec, self.seeds,
                               self._played.tolist())

    def log_batch(self, episodes: list[list[Episode]], actor_losses: list[float],
                  critic_losses: list[float]) -> None:
        """Batch agent: the update on the batch of ``episodes`` closes an epoch of every
        running lane."""
        self._add_losses(actor_losses, critic_losses)
        self._played += [len(lane_episodes) for lane_episodes in episodes]
        for lane in np.flatnonzero(self._running).tolist():
            for episode in episodes[lane]:
                self._returns[lane].append(float(episode.rewards.sum()))
                self._steps[lane] += len(episode)
            self._close_epoch(lane)
        self._drop_finished()

    def play_chunk(self) -> Block:
        """Online agent: every running lane steps until its chunk holds ``batch_size``
        transitions or its episode ends; a lane whose episode ended at the last update
        first starts the next one."""
        player = self.player
        for lane in np.flatnonzero(
                self._running & ((player.number < 0) | player.terminated
                                 | player.truncated)):
            player.start(lane, self.seeds[lane], int(player.number[lane]) + 1)
            self._chunk_starts[lane] = 0
        moving = np.flatnonzero(self._running).tolist()
        for _ in range(self.spec.batch_size):
            ended = player.step(self.net, moving)
            if ended:
                moving = [lane for lane in moving if lane not in ended]
                if not moving:
                    break
        return player.chunks(self._chunk_starts, self._running, self.spec)

    def log_chunk(self, actor_losses: list[float], critic_losses: list[float]) -> None:
        """Online agent: after the update on the chunks, the next chunk
        of each lane starts where this one ended; an epoch closes with its
        ``stage_size``-th episode."""
        player = self.player
        self._add_losses(actor_losses, critic_losses)
        self._chunk_starts = np.where(self._running, player.length, self._chunk_starts)
        for lane in np.flatnonzero(
                self._running & (player.terminated | player.truncated)).tolist():
            length = int(player.length[lane])
            self._returns[lane].append(float(player.rewards[lane, :length].sum()))
            self._steps[lane] += length
            if len(self._returns[lane]) == self.spec.stage_size:
                self._close_epoch(lane)
        self._drop_finished()

    def _add_losses(self, actor_losses: list[float], critic_losses: list[float]) -> None:
        """Sum each running lane's losses in float64, update after update: the same bits
        as Python's ``sum``."""
        losses = np.array([actor_losses, critic_losses]).T
        self._loss_sums[self._running] += losses[self._running]
        self._updates += self._running

    def _close_epoch(self, lane: int) -> None:
        """Log the lane's epoch (its losses are the mean over its updates) and start
        the next one."""
        actor_loss, critic_loss = (self._loss_sums[lane] / self._updates[lane]).tolist()
        log = self.logs[lane]
        if not log.epoch(self._returns[lane], actor_loss, critic_loss,
                         int(self._steps[lane])):
            log.finish(self.net.by_lane(self.net.parameters)[lane].numpy())
        self._running[lane] = log.running
        self._returns[lane] = []
        self._steps[lane] = self._updates[lane] = 0
        self._loss_sums[lane] = 0.0

    def _drop_finished(self) -> None:
        """Give up the lanes of finished runs, keeping a finished one beside
        a last runner."""
        keep = np.flatnonzero(self._running).tolist()
        if 0 < len(keep) < MIN_LANES:
            finished = np.flatnonzero(~self._running).tolist()
            keep = sorted(keep + finished[:MIN_LANES - len(keep)])
        if not keep or len(keep) == len(self.seeds):
            return
        self.seeds = [self.seeds[lane] for lane in keep]
        self.net, self.actor_opt, self.critic_opt = keep_lanes(self.spec, *self.agent,
                                                               keep, self.seeds)
        self.player.keep_lanes(keep)
        self.logs = [self.logs[lane] for lane in keep]
        self._returns = [self._returns[lane] for lane in keep]
        for name in ("_running", "_played", "_chunk_starts", "_steps",
                     "_loss_sums", "_updates"):
            setattr(self, name, getattr(self, name)[keep])

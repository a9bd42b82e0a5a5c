"""Collecting experience: episodes played in many CartPoles at once, and the blocks
of transitions learnt from.

The batch agent (essay Algorithm 1) plays whole episodes until a lane holds ``batch_size``
transitions; the online agent (Algorithm 2) learns from each lane's *chunk*,
its transitions since its last update. Both hand the learner the same thing, a
:class:`Block` of transitions.

Several runs (seeds) of one spec play together, one lane each (see
:mod:`acteach.networks`); every array below has a leading lane axis, and a lane only ever
reads its own rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from .envs import (ACTION_COUNT, OBSERVATION_SIZE, CartPoles, episode_streams,
                   sample_action, sample_actions)
from .networks import ActorCritic
from .returns import monte_carlo_targets
from .rules import stops_bootstrapping, zeroes_chunk_end
from .specs import ExperimentSpec

COLUMNS = ("obs", "next_obs", "actions", "rewards", "bootstrap_mask", "returns")
"""The per-row columns of a block, as :func:`stack_block` takes them."""

FEW_SLOTS = 12
"""Up to this many moving slots, :class:`Player` steps them one by one in Python floats
rather than with numpy: the two give the same bits, and below this count numpy's cost per
call outweighs the arithmetic it saves."""


def parallel_episodes(batch_size: int) -> int:
    """Episodes each lane of the batch agent plays side by side: enough to fill a batch
    with 50-step episodes, at most 16. The policy is frozen while a batch is collected,
    and every episode has its own random streams, so this changes speed only, never which
    episodes make a batch."""
    return min(16, max(1, batch_size // 50))


@dataclass
class Block:
    """A block of transitions (s_t, a_t, r_t, s_{t+1}): ``(lanes, rows)`` arrays,
    rows padded to a common length."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    bootstrap_mask: Tensor
    """1.0 where the target may use V(s_{t+1}), 0.0 where the episode is taken
    to have ended."""
    row_weights: Tensor
    """1/n on a lane's n real rows and 0 on padding: a weighted sum is then the
    lane's mean."""
    returns: Tensor | None = None
    """Monte-Carlo targets G_t, computed on each whole episode (batch agent only)."""


@dataclass
class Episode:
    """One finished (or running) episode: states s_0..s_T, actions, rewards and how
    it ended."""

    number: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool

    def __len__(self) -> int:
        return len(self.rewards)

    def rows(self, spec: ExperimentSpec) -> dict[str, np.ndarray]:
        """The episode's transitions; the last one stops bootstrapping by
        :func:`~acteach.rules.stops_bootstrapping`."""
        bootstrap_mask = np.ones(len(self), dtype=np.float32)
        if stops_bootstrapping(spec, self.terminated, self.truncated):
            bootstrap_mask[-1] = 0.0
        return {"obs": self.obs[:-1], "next_obs": self.obs[1:], "actions": self.actions,
                "rewards": self.rewards, "bootstrap_mask": bootstrap_mask}


def stack_block(lanes: Sequence[dict[str, np.ndarray]], width: int) -> Block:
    """Pad each lane's rows to ``width`` and stack them into one block, with row
    weights 1/n."""
    columns = {}
    for name in COLUMNS:
        if name not in lanes[0]:
            continue
        first = lanes[0][name]
        column = np.zeros((len(lanes), width, *first.shape[1:]), dtype=first.dtype)
        for lane, rows in enumerate(lanes):
            column[lane, :len(rows[name])] = rows[name]
        columns[name] = torch.from_numpy(column)
    row_weights = np.zeros((len(lanes), width), dtype=np.float32)
    for lane, rows in enumerate(lanes):
        count = len(rows["rewards"])
        row_weights[lane, :count] = 1.0 / max(count, 1)
    return Block(row_weights=torch.from_numpy(row_weights), **columns)


class Player:
    """Plays episodes in ``lanes x slots`` CartPoles, each slot acting with its own lane's
    current policy.

    Storage is pre-allocated per slot for the longest possible episode.
    """

    def __init__(self, spec: ExperimentSpec, lanes: int, slots: int) -> None:
        self.lanes, self.slots = lanes, slots
        count = lanes * slots
        self.envs = CartPoles(spec.env_id, count)
        steps = self.envs.max_steps
        self.obs = np.zeros((count, steps + 1, OBSERVATION_SIZE), dtype=np.float32)
        self.actions = np.zeros((count, steps), dtype=np.int64)
        self.rewards = np.zeros((count, steps), dtype=np.float32)
        self.uniforms = np.zeros((count, steps))
        self.length = np.zeros(count, dtype=np.int64)
        self.number = np.full(count, -1, dtype=np.int64)
        self.terminated = np.zeros(count, dtype=bool)
        self.truncated = np.zeros(count, dtype=bool)
        self.current = np.zeros((count, OBSERVATION_SIZE), dtype=np.float32)
        """Every slot's latest observation, ``obs[slot, length[slot]]``:
        the policy's input."""
        self._view_current()

    def _view_current(self) -> None:
        self._current_tensor = torch.from_numpy(self.current).view(self.lanes, self.slots,
                                                                   OBSERVATION_SIZE)

    def keep_lanes(self, lanes: Sequence[int]) -> None:
        """Keep only the slots of the lanes ``lanes`` (indices), renumbered in that order,
        with their episodes."""
        slots = [lane * self.slots + slot for lane in lanes for slot in range(self.slots)]
        for name in ("obs", "actions", "rewards", "uniforms", "length", "number",
                     "terminated", "truncated", "current"):
            setattr(self, name, getattr(self, name)[slots])
        self.envs.keep(slots)
        self.lanes = len(lanes)
        self._view_current()

    def start(self, slot: int, seed: int, number: int) -> None:
        """Begin episode ``number`` of run ``seed`` in ``slot``."""
        reset_seed, self.uniforms[slot] = episode_streams(seed, number,
                                                          self.envs.max_steps)
        self.obs[slot, 0] = self.current[slot] = self.envs.reset(slot, reset_seed)
        self.length[slot] = 0
        self.number[slot] = number
        self.terminated[slot] = self.truncated[slot] = False

    def step(self, net: ActorCritic, slots: list[int]) -> list[int]:
        """One step of each of ``slots`` (in increasing order), actions sampled from
        pi(.|s); returns the slots whose episode ended."""
        probabilities = (torch.softmax(net.logits(self._current_tensor), 2)
                         .view(len(self.length), ACTION_COUNT))
        if len(slots) <= FEW_SLOTS:
            return self._step_each(probabilities.tolist(), slots)
        return self._step_together(probabilities.numpy(), np.array(slots))

    def _step_together(self, probabilities: np.ndarray, slots: np.ndarray) -> list[int]:
        moving = np.zeros(len(self.length), dtype=bool)
        moving[slots] = True
        # slots that are not moving may be at the limit
        step = np.minimum(self.length, self.envs.max_steps - 1)
        actions = sample_actions(probabilities, self.uniforms[np.arange(len(step)), step])
        next_obs, rewards, terminated, truncated = self.envs.step(actions, moving)
        steps = self.length[slots]
        self.actions[slots, steps] = actions[slots]
        self.rewards[slots, steps] = rewards[slots]
        self.obs[slots, steps + 1] = self.current[slots] = next_obs[slots]
        self.length[slots] += 1
        self.terminated[slots], self.truncated[slots] = (terminated[slots],
                                                         truncated[slots])
        return slots[terminated[slots] | truncated[slots]].tolist()

    def _step_each(self, probabilities: list[list[float]], slots: list[int]) -> list[int]:
        ended = []
        for slot in slots:
            step = int(self.length[slot])
            action = sample_action(probabilities[slot], self.uniforms[slot, step].item())
            state, reward, terminated, truncated = self.envs.step_one(slot, action)
            self.actions[slot, step] = action
            self.rewards[slot, step] = reward
            self.obs[slot, step + 1] = self.current[slot] = state
            self.length[slot] = step + 1
            # both flags were cleared when the episode started
            if terminated or truncated:
                self.terminated[slot], self.truncated[slot] = terminated, truncated
                ended.append(slot)
        return ended

    def episode(self, slot: int) -> Episode:
        """A copy of the episode in ``slot`` so far."""
        length = self.length[slot]
        return Episode(int(self.number[slot]), self.obs[slot, :length + 1].copy(),
                       self.actions[slot, :length].copy(),
                       self.rewards[slot, :length].copy(),
                       bool(self.terminated[slot]), bool(self.truncated[slot]))

    def chunks(self, chunk_starts: np.ndarray, running: np.ndarray,
               spec: ExperimentSpec) -> Block:
        """Every lane's transitions from step ``chunk_starts[lane]`` of its episode on,
        ``batch_size`` rows per lane at most (one slot per lane; none for the lanes not
        ``running``).

        A chunk ends where its episode ended or after ``batch_size`` steps. With the 2019
        bootstrap agent, the chunk's last transition always bootstraps from 0,
        also mid-episode (``quirks.zero_bootstrap_at_chunk_end``; 2019 behaviour:
        see the appendix *What the 2019 code did*).
        """
        width = spec.batch_size
        counts = np.where(running, self.length - chunk_starts, 0)
        real = np.arange(width) < counts[:, None]
        lane = np.arange(len(counts))[:, None]
        # padding reads step 0, then is zeroed
        step = np.where(real, chunk_starts[:, None] + np.arange(width), 0)
        columns = {"obs": np.where(real[..., None], self.obs[lane, step], 0),
                   "next_obs": np.where(real[..., None], self.obs[lane, step + 1], 0),
                   "actions": np.where(real, self.actions[lane, step], 0),
                   "rewards": np.where(real, self.rewards[lane, step], 0),
                   "bootstrap_mask": real.astype(np.float32)}
        if zeroes_chunk_end(spec):
            stops = running
        else:
            stops = running & stops_bootstrapping(spec, self.terminated, self.truncated)
        columns["bootstrap_mask"][stops, counts[stops] - 1] = 0.0
        row_weights = (np.where(real, 1.0 / np.maximum(counts, 1)[:, None], 0.0)
                       .astype(np.float32))
        return Block(row_weights=torch.from_numpy(row_weights),
                           **{name: torch.from_numpy(column)
                              for name, column in columns.items()})


class BatchCollection:
    """One lane's episodes for one batch: numbered from ``first``, started while the batch
    may still need them.

    ``steps`` counts the transitions of every started episode, ended or running, so that
    asking whether the batch could still be short costs nothing. The leading episodes that
    have ended are summed once (``settled``, ``settled_steps``): once the batch is full,
    only the few after them are looked at on every step.
    """

    def __init__(self, lane: int, seed: int, first: int, batch_size: int,
                 slots: int) -> None:
        self.lane, self.seed, self.first, self.batch_size = lane, seed, first, batch_size
        self.slots = list(range(lane * slots, (lane + 1) * slots))
        self.free = list(reversed(self.slots))
        self.started: list[int] = []         # episode numbers in order
        self.slot_of: dict[int, int] = {}    # running episode -> slot
        self.finished: dict[int, Episode] = {}
        self.steps = 0                       # transitions in the started episodes so far
        self.settled = 0                     # started[:settled] have all ended ...
        self.settled_steps = 0               # ... and hold this many transitions

    def _length(self, player: Player, number: int) -> int:
        return (len(self.finished[number]) if number in self.finished
                else int(player.length[self.slot_of[number]]))

    def fill(self, player: Player) -> None:
        """Start episodes while the episodes started so far might not fill the batch."""
        while self.free and self.steps < self.batch_size:
            number = self.first + len(self.started)
            slot = self.free.pop()
            player.start(slot, self.seed, number)
            self.started.append(number)
            self.slot_of[number] = slot

    def stepped(self) -> None:
        """Every running episode has one more transition."""
        self.steps += len(self.slot_of)

    def finish(self, player: Player, slot: int) -> None:
        episode = player.episode(slot)
        self.finished[episode.number] = episode
        del self.slot_of[episode.number]
        self.free.append(slot)

    def drop_unneeded(self, player: Player) -> None:
        """Stop episodes that start after the batch is already full, whatever their length
        turns out to be."""
        if self.steps < self.batch_size:
            return  # then no leading run of the started episodes is full either
        while (self.settled < len(self.started)
               and self.started[self.settled] in self.finished):
            self.settled_steps += len(self.finished[self.started[self.settled]])
            self.settled += 1
            if self.settled_steps >= self.batch_size:
                self._drop_from(player, self.settled)
                return
        before = self.settled_steps
        for index in range(self.settled, len(self.started)):
            if before >= self.batch_size:
                self._drop_from(player, index)
                return
            before += self._length(player, self.started[index])

    def _drop_from(self, player: Player, index: int) -> None:
        for late in self.started[index:]:
            self.steps -= self._length(player, late)
            if late in self.slot_of:
                self.free.append(self.slot_of.pop(late))
        del self.started[index:]

    def episodes(self) -> list[Episode]:
        """The episodes that make the batch: all started ones once every one of them
        has ended."""
        return [self.finished[number] for number in self.started]


def collect_batches(net: ActorCritic, player: Player, spec: ExperimentSpec,
                    seeds: Sequence[int],
                    firsts: Sequence[int]) -> tuple[Block, list[list[Episode]]]:
    """Whole episodes per lane (lane i plays run ``seeds[i]`` from its episode
    ``firsts[i]`` on) until they hold ``batch_size`` transitions.

    Returns the block (each lane cut to exactly ``batch_size`` rows unless
    ``quirks.cut_last_episode`` is off) and, per lane, the episodes that fed it, each
    played to its end. The Monte-Carlo targets of an episode are computed on the whole
    episode, before the cut (2019 behaviour: see the appendix *What the 2019 code did*).
    """
    lanes = [BatchCollection(lane, seed, first, spec.batch_size, player.slots)
             for lane, (seed, first) in enumerate(zip(seeds, firsts))]
    while True:
        for lane in lanes:
            lane.fill(player)
        moving = [slot for lane in lanes for slot in sorted(lane.slot_of.values())]
        if not moving:
            break
        for lane in lanes:
            lane.stepped()  # before finish() forgets the episodes that end in this step
        for slot in player.step(net, moving):
            lanes[slot // player.slots].finish(player, int(slot))
        for lane in lanes:
            lane.drop_unneeded(player)
    episodes = [lane.episodes() for lane in lanes]
    rows = [batch_rows(lane_episodes, spec) for lane_episodes in episodes]
    return stack_block(rows, batch_width(spec, player.envs.max_steps)), episodes


def batch_width(spec: ExperimentSpec, max_steps: int) -> int:
    """The rows of every lane's block: what the spec allows at most, never what the lanes
    beside it happen to hold.

    A block's width changes how the matrix library sums over its rows, padding included,
    so a width taken from the longest lane would make a run's bits depend on its
    neighbours. Cut batches hold exactly ``batch_size`` rows; uncut ones at most
    ``batch_size - 1`` plus one whole episode.
    """
    return (spec.batch_size if spec.quirks.cut_last_episode
            else spec.batch_size - 1 + max_steps)


def batch_rows(episodes: list[Episode], spec: ExperimentSpec) -> dict[str, np.ndarray]:
    """One lane's batch: its episodes' transitions in order, with Monte-Carlo targets,
    cut to ``batch_size``."""
    parts = [episode.rows(spec) for episode in episodes]
    if spec.target == "monte_carlo":
        for part, episode in zip(parts, episodes):
            part["returns"] = monte_carlo_targets(torch.from_numpy(episode.rewards),
                                                  spec.gamma, spec.discounted).numpy()
    rows = {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}
    if spec.quirks.cut_last_episode:
        rows = {name: column[:spec.batch_size] for name, column in rows.items()}
    return rows

"""Batch (essay Algorithm 1) and online (Algorithm 2) one-step actor-critic, with the 2019 semantics.

Both algorithms learn from the same kind of data, a block of :class:`Transitions`, with the same
:func:`update`; they differ in when a block is ready. The batch agent collects whole episodes until it has
``batch_size`` transitions and then learns once; the online agent learns every ``batch_size`` steps and at
every episode end, inside its episodes. Section numbers refer to the behaviour specification of the 2019 code.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from .envs import episode_streams, make_env, network_seed, sample_action
from .networks import ActorCritic, Adam, actor_optimizer, critic_optimizer
from .results import RunResult
from .returns import advantage, bootstrap_targets, monte_carlo_targets
from .specs import ExperimentSpec

EpochCallback = Callable[[int], None]

PARALLEL_EPISODES = 16
"""Episodes the batch agent simulates side by side. The policy is frozen while a batch is collected, so this
changes only speed, never which episodes make up a batch."""


@dataclass
class Transitions:
    """A block of transitions (s_t, a_t, r_t, s_{t+1}), one row each, ready for an update."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    bootstraps: Tensor
    """1.0 where the target may use V(s_{t+1}), 0.0 where the episode is taken to have ended."""
    returns: Tensor | None = None
    """Monte-Carlo targets G_t, computed on each whole episode (batch agent only)."""


class Episode:
    """The record of one episode as it is played."""

    def __init__(self, number: int, seed: int, env) -> None:
        self.number = number
        reset_seed, self.rng = episode_streams(seed, number)
        self.obs, _ = env.reset(seed=reset_seed)
        self.observations: list[np.ndarray] = []
        self.actions: list[int] = []
        self.rewards: list[float] = []
        self.terminated = self.truncated = False

    def step(self, env, probabilities: list[float]) -> bool:
        """Sample an action, take it, record the transition; True when the episode is over."""
        action = sample_action(probabilities, self.rng.random())
        next_obs, reward, self.terminated, self.truncated, _ = env.step(action)
        self.observations.append(self.obs)
        self.actions.append(action)
        self.rewards.append(float(reward))
        self.obs = next_obs
        return self.terminated or self.truncated

    def __len__(self) -> int:
        return len(self.rewards)

    def transitions(self, spec: ExperimentSpec, start: int = 0) -> Transitions:
        """Rows ``start..`` of this episode; the last row ends the episode if it is over (quirk 2's rule)."""
        count = len(self) - start
        bootstraps = torch.ones(count)
        if (self.terminated or self.truncated) and _stops_bootstrap(spec, self.terminated, self.truncated):
            bootstraps[-1] = 0.0
        observations = self.observations[start:] + [self.obs]
        states = torch.from_numpy(np.stack(observations)).to(torch.float32)
        return Transitions(obs=states[:-1], actions=torch.tensor(self.actions[start:]),
                           rewards=torch.tensor(self.rewards[start:], dtype=torch.float32),
                           next_obs=states[1:], bootstraps=bootstraps)


def _stops_bootstrap(spec: ExperimentSpec, terminated: bool, truncated: bool) -> bool:
    if spec.quirks.terminal == "done":
        return terminated or truncated
    if spec.quirks.terminal == "terminated":
        return terminated
    return False


def action_probabilities(net: ActorCritic, observations: np.ndarray) -> list[list[float]]:
    """pi(.|s) for each row of ``observations``, as Python floats for sampling."""
    return torch.softmax(net.logits(torch.from_numpy(observations)), 1).tolist()


def update(net: ActorCritic, actor_opt: Adam, critic_opt: Adam, data: Transitions,
           spec: ExperimentSpec) -> tuple[float, float]:
    """One actor step and ``critic_steps`` critic steps on one block; returns both losses before the update.

    ``actor_first`` (sections 3.3, 4.3): the advantage uses the critic as it was when the block was collected,
    then the critic is fitted to targets that stay fixed. ``critic_first`` (section 5): the critic is fitted
    first and the actor's advantage uses the fitted critic.
    """
    targets, values = critic_targets_and_values(net, data, spec)
    advantages = advantage(targets, values)
    critic_loss = torch.dot(advantages, advantages).item() / advantages.shape[0]
    if spec.quirks.update_order == "actor_first":
        actor_loss = step_actor(net, actor_opt, data, advantages, spec)
        fit_critic(net, critic_opt, data, targets, spec)
    else:
        actor_loss = net.policy_loss(data.obs, data.actions, advantages)
        fit_critic(net, critic_opt, data, targets, spec)
        step_actor(net, actor_opt, data, advantage(*critic_targets_and_values(net, data, spec)), spec)
    return actor_loss, critic_loss


def critic_targets_and_values(net: ActorCritic, data: Transitions, spec: ExperimentSpec) -> tuple[Tensor, Tensor]:
    """The critic targets y_t and the current V(s_t).

    y_t is the Monte-Carlo return G_t, or the bootstrap estimate r_t + gamma V(s_{t+1}) from the current critic.
    """
    if spec.target == "monte_carlo":
        return data.returns, net.values(data.obs)
    count = data.obs.shape[0]
    values = net.values(torch.cat((data.obs, data.next_obs)))
    return bootstrap_targets(data.rewards, values[count:], data.bootstraps, spec.gamma), values[:count]


def step_actor(net: ActorCritic, actor_opt: Adam, data: Transitions, advantages: Tensor,
               spec: ExperimentSpec) -> float:
    """One Adam step on L_actor = -mean log pi(a_t|s_t) A_t; returns the loss before the step."""
    if spec.quirks.normalize_advantage:
        advantages = (advantages - advantages.mean()) / (advantages.std(correction=0) + 1e-8)
    loss = net.policy_loss_backward(data.obs, data.actions, advantages)
    actor_opt.step()
    return loss


def fit_critic(net: ActorCritic, critic_opt: Adam, data: Transitions, targets: Tensor,
               spec: ExperimentSpec) -> None:
    """``critic_steps`` Adam steps on the critic loss; targets stay fixed unless ``quirks.refresh_targets``."""
    for step in range(spec.critic_steps):
        if spec.target == "two_input":
            net.td_loss_backward(data.obs, data.next_obs, data.rewards, data.bootstraps, spec.gamma,
                                 residual=spec.quirks.residual_gradient)
        else:
            if step > 0 and spec.quirks.refresh_targets:
                targets = critic_targets_and_values(net, data, spec)[0]
            net.value_loss_backward(data.obs, targets)
        critic_opt.step()


def collect_batch(net: ActorCritic, envs: list, spec: ExperimentSpec, seed: int,
                  first_episode: int) -> tuple[Transitions, list[Episode]]:
    """Whole episodes ``first_episode, first_episode + 1, ...`` until they hold ``batch_size`` transitions.

    Returns the batch (cut to exactly ``batch_size`` rows unless ``quirks.cut_last_episode`` is off) and the
    episodes that fed it, each played to its end (section 3.1). Episodes are simulated ``len(envs)`` at a
    time; one that turns out to start after the batch is full is dropped unseen, exactly as if the episodes
    had been played one after another.
    """
    started: list[Episode] = []
    running: dict[int, Episode] = {}
    free = list(range(len(envs)))
    while True:
        while free and sum(map(len, started)) < spec.batch_size:
            slot = free.pop()
            episode = Episode(first_episode + len(started), seed, envs[slot])
            started.append(episode)
            running[slot] = episode
        if not running:
            break
        slots = list(running)
        probabilities = action_probabilities(net, np.stack([running[slot].obs for slot in slots]))
        for slot, probs in zip(slots, probabilities):
            if running[slot].step(envs[slot], probs):
                del running[slot]
                free.append(slot)
        _drop_unneeded(started, running, free, spec.batch_size)
    needed = _episodes_needed(started, spec.batch_size)
    episodes = started[:needed]
    blocks = [episode.transitions(spec) for episode in episodes]
    for block, episode in zip(blocks, episodes):
        if spec.target == "monte_carlo":
            block.returns = monte_carlo_targets(block.rewards, spec.gamma, spec.discounted)
    batch = Transitions(**{field: torch.cat([getattr(block, field) for block in blocks])
                           for field in ("obs", "actions", "rewards", "next_obs", "bootstraps")},
                        returns=torch.cat([block.returns for block in blocks])
                        if spec.target == "monte_carlo" else None)
    if spec.quirks.cut_last_episode:
        batch = Transitions(*(None if column is None else column[:spec.batch_size]
                              for column in (batch.obs, batch.actions, batch.rewards, batch.next_obs,
                                             batch.bootstraps, batch.returns)))
    return batch, episodes


def _episodes_needed(started: list[Episode], batch_size: int) -> int:
    total = 0
    for count, episode in enumerate(started, start=1):
        total += len(episode)
        if total >= batch_size:
            return count
    return len(started)


def _drop_unneeded(started: list[Episode], running: dict[int, Episode], free: list[int],
                   batch_size: int) -> None:
    """Stop episodes that start after the batch is already full whatever their length."""
    before = 0
    for episode in started:
        if before >= batch_size:
            for slot, other in list(running.items()):
                if other.number >= episode.number:
                    del running[slot]
                    free.append(slot)
            del started[started.index(episode):]
            return
        before += len(episode)


def train_batch(spec: ExperimentSpec, seed: int, on_epoch: EpochCallback | None = None) -> RunResult:
    """Essay Algorithm 1: collect a batch with the current policy, then one actor and ``critic_steps`` critic updates."""
    envs = [make_env(spec.env_id) for _ in range(PARALLEL_EPISODES)]
    net, actor_opt, critic_opt = make_agent(spec, seed, envs[0])
    log = RunLog(spec, seed)
    episodes_so_far = 0
    for epoch in range(spec.max_epoch):
        batch, episodes = collect_batch(net, envs, spec, seed, episodes_so_far)
        episodes_so_far += len(episodes)
        actor_loss, critic_loss = update(net, actor_opt, critic_opt, batch, spec)
        if not log.epoch([sum(e.rewards) for e in episodes], [actor_loss], [critic_loss],
                         sum(map(len, episodes))):
            break
        if on_epoch is not None:
            on_epoch(1)
    return log.result(net)


def train_online(spec: ExperimentSpec, seed: int, on_epoch: EpochCallback | None = None) -> RunResult:
    """Essay Algorithm 2: learn inside episodes, from every chunk of ``batch_size`` steps and every episode end.

    An epoch is ``stage_size`` episodes, a unit of logging only (section 4.1).
    """
    env = make_env(spec.env_id)
    net, actor_opt, critic_opt = make_agent(spec, seed, env)
    log = RunLog(spec, seed)
    episode_number = 0
    for epoch in range(spec.max_epoch):
        returns, actor_losses, critic_losses, steps = [], [], [], 0
        for _ in range(spec.stage_size):
            episode = Episode(episode_number, seed, env)
            episode_number += 1
            chunk_start, over = 0, False
            while not over:
                over = episode.step(env, action_probabilities(net, episode.obs[None])[0])
                if over or len(episode) - chunk_start == spec.batch_size:
                    chunk = online_chunk(episode, chunk_start, spec)
                    actor_loss, critic_loss = update(net, actor_opt, critic_opt, chunk, spec)
                    actor_losses.append(actor_loss)
                    critic_losses.append(critic_loss)
                    chunk_start = len(episode)
            returns.append(sum(episode.rewards))
            steps += len(episode)
        if not log.epoch(returns, actor_losses, critic_losses, steps):
            break
        if on_epoch is not None:
            on_epoch(1)
    return log.result(net)


def online_chunk(episode: Episode, start: int, spec: ExperimentSpec) -> Transitions:
    """The episode's transitions since the last update. With the 2019 bootstrap agent, the chunk's last
    transition always bootstraps from 0, also mid-episode (section 4.2, quirk 1)."""
    chunk = episode.transitions(spec, start)
    if spec.target == "bootstrap" and spec.quirks.zero_bootstrap_at_chunk_end:
        chunk.bootstraps[-1] = 0.0
    return chunk


def make_agent(spec: ExperimentSpec, seed: int, env) -> tuple[ActorCritic, Adam, Adam]:
    """Networks initialised from the run's seed, and the actor's and the critic's Adam (section 1.6)."""
    net = ActorCritic(spec, env.observation_space.shape[0], env.action_space.n, network_seed(seed))
    return net, actor_optimizer(net, spec), critic_optimizer(net, spec)


class RunLog:
    """Per-epoch metrics as the 2019 code logged them (section 7), and divergence detection."""

    def __init__(self, spec: ExperimentSpec, seed: int) -> None:
        self.spec, self.seed = spec, seed
        self.average_return: list[float] = []
        self.actor_loss: list[float] = []
        self.critic_loss: list[float] = []
        self.env_steps: list[int] = []
        self.episode_returns: list[float] = []
        self.diverged_at: int | None = None
        self.started = time.perf_counter()

    def epoch(self, returns: list[float], actor_losses: list[float], critic_losses: list[float],
              steps: int) -> bool:
        """Record one epoch; False (and the run marked diverged) when a loss is NaN or infinite."""
        if not all(map(math.isfinite, actor_losses + critic_losses)):
            self.diverged_at = len(self.average_return)
            return False
        self.episode_returns.extend(returns)
        self.average_return.append(sum(returns) / len(returns))
        self.actor_loss.append(sum(actor_losses) / len(actor_losses))
        self.critic_loss.append(sum(critic_losses) / len(critic_losses))
        self.env_steps.append((self.env_steps[-1] if self.env_steps else 0) + steps)
        return True

    def result(self, net: ActorCritic) -> RunResult:
        return RunResult(tag=self.spec.tag, spec_key=self.spec.key(), seed=self.seed,
                         average_return=self.average_return, actor_loss=self.actor_loss,
                         critic_loss=self.critic_loss, env_steps=self.env_steps,
                         episode_returns=self.episode_returns, diverged_at=self.diverged_at,
                         parameter_hash=RunResult.hash_parameters(net.parameters.numpy()),
                         wall_seconds=time.perf_counter() - self.started)


def train(spec: ExperimentSpec, seed: int, on_epoch: EpochCallback | None = None) -> RunResult:
    """Train one run of ``spec`` with ``seed``; what :func:`acteach.run` does in each worker."""
    torch.set_num_threads(1)
    return (train_batch if spec.algorithm == "batch" else train_online)(spec, seed, on_epoch)

"""Learning: batch (essay Algorithm 1) and online (Algorithm 2) one-step actor-critic,
with the 2019 semantics.

Both algorithms learn from the same kind of data, a block of transitions
(:mod:`acteach.collection`), with the same :func:`update`; they differ in when a block
is ready. The batch agent plays whole episodes until it has ``batch_size`` transitions
and then learns once; the online agent learns every ``batch_size`` steps and at every
episode end, inside its episodes. Several runs (seeds) of a spec train side by side,
one lane each, in one :class:`~acteach.lanes.Lanes` (2019 behaviour: see the appendix
*What the 2019 code did*).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from .collection import Block, parallel_episodes
from .cpu import set_training_threads
from .lanes import MIN_LANES, EpochCallback, Lanes
from .networks import ActorCritic, Adam
from .record import RunResult
from .returns import advantage, bootstrap_targets
from .rules import standardized_advantages
from .specs import ExperimentSpec

L2_CACHE_BYTES = 4 * 2**20
"""A core's L2 cache on the machines the speed figures come from. Batch critic fitting
streams one ``(lanes, batch_size, width)`` activation block per layer; once those outgrow
the cache, each lane costs up to twice as much, so :func:`lane_groups` trains the seeds
of a large batch in groups that fit."""


def update(net: ActorCritic, actor_opt: Adam, critic_opt: Adam, data: Block,
           spec: ExperimentSpec) -> tuple[list[float], list[float]]:
    """One actor step and ``critic_steps`` critic steps on one block; returns both losses
    (per lane) before it.

    ``actor_first``: the advantage uses the critic as it was when the block was collected,
    then the critic is fitted to targets that stay fixed. ``critic_first`` (the two-input
    agent): the critic is fitted first and the actor's advantage uses the fitted critic.
    """
    targets, values = critic_targets_and_values(net, data, spec)
    advantages = advantage(targets, values)
    critic_loss = (advantages * advantages * data.row_weights).sum(1)
    if spec.quirks.update_order == "actor_first":
        actor_loss = step_actor(net, actor_opt, data, advantages, spec)
        fit_critic(net, critic_opt, data, targets, spec)
    else:
        actor_loss = net.policy_loss(data.obs, data.actions, advantages, data.row_weights)
        fit_critic(net, critic_opt, data, targets, spec)
        step_actor(net, actor_opt, data,
                   advantage(*critic_targets_and_values(net, data, spec)), spec)
    return actor_loss.tolist(), critic_loss.tolist()


def critic_targets_and_values(net: ActorCritic, data: Block,
                              spec: ExperimentSpec) -> tuple[Tensor, Tensor]:
    """The critic targets y_t and the current V(s_t).

    y_t is the Monte-Carlo return G_t, or the bootstrap estimate
    r_t + gamma m_t V(s_{t+1}) from the current critic, with the bootstrap mask m_t.
    """
    if spec.target == "monte_carlo":
        return data.returns, net.values(data.obs)
    rows = data.obs.shape[1]
    values = net.values(torch.cat((data.obs, data.next_obs), 1))
    return (bootstrap_targets(data.rewards, values[:, rows:], data.bootstrap_mask,
                              spec.gamma),
            values[:, :rows])


def step_actor(net: ActorCritic, actor_opt: Adam, data: Block, advantages: Tensor,
               spec: ExperimentSpec) -> Tensor:
    """One Adam step on L_actor = -mean log pi(a_t|s_t) A_t; returns the loss before
    the step."""
    if spec.quirks.normalize_advantage:
        advantages = standardized_advantages(advantages, data.row_weights)
    loss = net.policy_loss_backward(data.obs, data.actions, advantages, data.row_weights)
    actor_opt.step()
    return loss


def fit_critic(net: ActorCritic, critic_opt: Adam, data: Block, targets: Tensor,
               spec: ExperimentSpec) -> None:
    """``critic_steps`` Adam steps on the critic loss; targets stay fixed unless
    ``quirks.refresh_targets``."""
    for step in range(spec.critic_steps):
        if spec.target == "two_input":
            net.td_loss_backward(data.obs, data.next_obs, data.rewards,
                                 data.bootstrap_mask, data.row_weights,
                                 spec.gamma, residual=spec.quirks.residual_gradient)
        else:
            if step > 0 and spec.quirks.refresh_targets:
                targets = critic_targets_and_values(net, data, spec)[0]
            net.value_loss_backward(data.obs, targets, data.row_weights)
        critic_opt.step()


def train_batch(spec: ExperimentSpec, seeds: Sequence[int],
                on_epoch: EpochCallback | None = None) -> list[RunResult]:
    """Essay Algorithm 1 for each seed: collect a batch with the current policy,
    then update once.

    An update is one actor step and ``critic_steps`` critic steps on the whole batch.
    """
    lanes = Lanes(spec, seeds, slots=parallel_episodes(spec.batch_size),
                  on_epoch=on_epoch)
    while lanes.running:
        # 1. run the policy: whole episodes
        batch, episodes = lanes.collect_batch()
        # 2.-5. evaluate A, improve pi, fit V (in the order of quirks.update_order)
        actor_losses, critic_losses = update(*lanes.agent, batch, spec)
        lanes.log_batch(episodes, actor_losses, critic_losses)
    return lanes.results()


def train_online(spec: ExperimentSpec, seeds: Sequence[int],
                 on_epoch: EpochCallback | None = None) -> list[RunResult]:
    """Essay Algorithm 2 for each seed: learn inside episodes, from every ``batch_size``
    steps and every episode end.

    An epoch is ``stage_size`` episodes, a unit of logging only. Each lane's updates are
    the ones it would make alone: lanes wait for each other only between updates.
    """
    lanes = Lanes(spec, seeds, slots=1, on_epoch=on_epoch)
    while lanes.running:
        # 1. run the policy: up to batch_size steps
        chunk = lanes.play_chunk()
        # 2.-5. evaluate A, improve pi, fit V (in the order of quirks.update_order)
        actor_losses, critic_losses = update(*lanes.agent, chunk, spec)
        lanes.log_chunk(actor_losses, critic_losses)
    return lanes.results()


def lane_groups(spec: ExperimentSpec, seeds: Sequence[int]) -> list[list[int]]:
    """The seeds in groups that train one after the other, as even as possible: all
    together, unless a batch spec's critic activations would outgrow
    :data:`L2_CACHE_BYTES`. A run's bits do not depend on its group."""
    seeds = list(seeds)
    if spec.algorithm == "online":
        return [seeds]
    # bytes of one lane's widest float32 activation block
    widest = spec.batch_size * max(spec.hidden) * 4
    # a smaller group would train beside spare lanes
    fitting = max(MIN_LANES, L2_CACHE_BYTES // widest)
    count = max(1, len(seeds) // fitting)
    return [seeds[group * len(seeds) // count:(group + 1) * len(seeds) // count]
            for group in range(count)]


def train(spec: ExperimentSpec, seeds: Sequence[int],
          on_epoch: EpochCallback | None = None) -> list[RunResult]:
    """Train one run of ``spec`` per seed, side by side; what :func:`acteach.run` does
    in each worker."""
    set_training_threads()
    algorithm = train_batch if spec.algorithm == "batch" else train_online
    results = {}
    # The gradients are written out by hand, so autograd has nothing to record:
    # with it switched off, each tensor operation goes straight to its kernel (the same
    # kernels, so the same numbers). A diverging run's NaNs are recorded as its result
    # (RunResult.diverged_at), not warned about in every product.
    with torch.inference_mode(), np.errstate(invalid="ignore", over="ignore"):
        for group in lane_groups(spec, seeds):
            results.update((run.seed, run) for run in algorithm(spec, group, on_epoch))
    return [results[seed] for seed in seeds]

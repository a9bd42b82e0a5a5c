"""A measurement: how much a baseline and a critic lower the variance of the
policy-gradient estimate.

With a fixed policy pi_theta (a freshly initialised actor), every episode gives one
estimate of the gradient, g = sum_t grad log pi(a_t|s_t) Psi_t, for several choices
of the weight Psi_t:

* ``reward_to_go``: Psi_t = Q_t, the (undiscounted) return from step t on;
* ``average_return_baseline``: Psi_t = Q_t - b, with b the average return of the episodes;
* ``critic_baseline``: Psi_t = Q_t - V(s_t), with V a critic fitted to Monte-Carlo returns
  of other episodes;
* ``one_step_advantage``: Psi_t = r_t + V(s_{t+1}) - V(s_t), the actor-critic's
  advantage estimate.

The variance of an estimator is the mean, over the actor's parameters, of the variance
of g across episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from .algorithms import fit_critic
from .collection import Player, collect_batches, stack_block
from .envs import ACTION_COUNT, OBSERVATION_SIZE
from .lanes import make_agent
from .networks import MLP, ActorCritic
from .returns import reward_to_go
from .experiments import get_spec
from .specs import ExperimentSpec

ESTIMATORS = ("reward_to_go", "average_return_baseline", "critic_baseline",
              "one_step_advantage")


@dataclass
class VarianceReport:
    """Per estimator: the variance of the single-episode gradient estimate, and its ratio
    to reward-to-go."""

    episodes: int
    mean_length: float
    variance: dict[str, float]
    average_return: float
    """The baseline b of ``average_return_baseline``: the mean return of the
    measured episodes."""
    gradients: dict[str, torch.Tensor] = field(repr=False)
    """Per estimator, the single-episode gradient estimates whose variance is reported,
    one row per episode."""

    def ratio(self, estimator: str) -> float:
        return self.variance[estimator] / self.variance["reward_to_go"]

    def text(self) -> str:
        lines = [f"{self.episodes} episodes of the initial policy, mean length "
                 f"{self.mean_length:.1f} steps",
                 f"{'weight Psi_t':<26}{'variance':>12}{'ratio':>8}"]
        for name in ESTIMATORS:
            lines.append(
                f"{name:<26}{self.variance[name]:>12.4g}{self.ratio(name):>8.3f}")
        return "\n".join(lines)


def gradient_variance(spec: ExperimentSpec | None = None, seed: int = 0,
                      steps: int = 10_000, critic_steps: int = 300) -> VarianceReport:
    """Measure the four estimators on about ``steps`` environment steps of episodes (and
    as many for the critic)."""
    spec = (spec or get_spec("BMCSP-A")).replace(batch_size=steps // 2, discounted=False,
                                                 critic_steps=critic_steps,
                                                 quirks={"cut_last_episode": False})
    net, _, critic_opt = make_agent(spec, [seed, seed])
    player = Player(spec, 2, 16)
    training, _ = collect_batches(net, player, spec, [seed, seed], [2_000_000, 3_000_000])
    fit_critic(net, critic_opt, training, training.returns, spec)
    _, lanes = collect_batches(net, player, spec, [seed, seed], [0, 1_000_000])
    episodes = lanes[0] + lanes[1]
    gradients = {name: per_episode_gradients(net, spec, episodes, name)
                 for name in ESTIMATORS}
    variance = {name: float(grads.var(0).mean()) for name, grads in gradients.items()}
    average_return = float(np.mean([episode.rewards.sum() for episode in episodes]))
    return VarianceReport(len(episodes), float(np.mean([len(e) for e in episodes])),
                          variance, average_return, gradients)


def per_episode_gradients(net: ActorCritic, spec: ExperimentSpec, episodes: list,
                          estimator: str) -> torch.Tensor:
    """One row per episode: the gradient of sum_t log pi(a_t|s_t) Psi_t at lane 0's
    actor parameters."""
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}; "
                         f"got {estimator!r}")
    if spec.network != "split":
        raise ValueError("the measurement needs a split network (the actor's own "
                         f"parameters); got {spec.network!r}")
    average_return = float(np.mean([episode.rewards.sum() for episode in episodes]))
    rows = [episode.rows(spec) for episode in episodes]
    width = max(len(episode) for episode in episodes)
    psi = torch.zeros(len(episodes), width)
    for index, (episode, part) in enumerate(zip(episodes, rows)):
        states = torch.from_numpy(episode.obs)
        # s_0..s_T under lane 0's critic
        values = net.values(torch.stack((states, states)))[0]
        rewards = torch.from_numpy(episode.rewards)
        returns = reward_to_go(rewards)
        weight = {"reward_to_go": lambda: returns,
                  "average_return_baseline": lambda: returns - average_return,
                  "critic_baseline": lambda: returns - values[:-1],
                  "one_step_advantage": lambda: (
                      rewards + torch.from_numpy(part["bootstrap_mask"]) * values[1:]
                      - values[:-1])}[estimator]()
        psi[index, :len(weight)] = weight
    copies = ActorCritic(spec, OBSERVATION_SIZE, ACTION_COUNT, [0] * len(episodes))
    copies.parameters.copy_(_replicate(net, len(episodes)))
    block = stack_block(rows, width)
    # sums over steps
    copies.policy_loss_backward(block.obs, block.actions, psi,
                                (block.row_weights > 0).float())
    return -copies.by_lane(copies.gradients)[
        :, :MLP.parameter_count(copies.actor_head.sizes)]


def _replicate(net: ActorCritic, lanes: int) -> torch.Tensor:
    """Lane 0's parameters repeated ``lanes`` times, in the flat layer-by-layer layout."""
    blocks = []
    for part in (net.actor_head, net.trunk, net.critic_head):
        if part is None:
            continue
        for weight, bias in zip(part.weights, part.biases):
            for tensor in (weight, bias):
                blocks.append(tensor[:1].expand(lanes, *tensor.shape[1:]).reshape(-1))
    return torch.cat(blocks)

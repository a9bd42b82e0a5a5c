"""One-step Advantage Actor-Critic on CartPole, one run with one seed,
to be read top to bottom.

The book shows this file beside its equations. It computes what the training engine
(:mod:`acteach.algorithms`) computes, the plain way: ``torch.nn`` modules, autograd,
a gymnasium loop, one run at a time. (The engine trains many seeds side by side with
hand-written gradients: fast, and hard to read.) Both follow the same rules, stated
once in :mod:`acteach.rules` (the layout, the initialisation, where V(s_{t+1}) counts
as 0, TF1's Adam) and :mod:`acteach.returns` (the targets and the advantage); each 2019
quirk is a branch on ``spec.quirks`` there or here. Tests check that one update of each
gives the same numbers to float32 rounding, and that both play the same episodes.

A run is a function of (spec, seed): the weights come from the run's network seed,
and every episode draws its start state and the uniform numbers that pick its actions from
a stream of its own (:mod:`acteach.envs`). Notation follows Sutton & Barto: s_t, a_t, r_t,
discount gamma, policy pi(a|s), critic V(s), targets y_t.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor, nn

from .cpu import set_training_threads
from .envs import episode_streams, network_seed, sample_action
from .record import RunLog, RunResult
from .returns import advantage, bootstrap_targets, reward_to_go_elementwise
from .rules import (ADAM_EPSILON, initialize_kernel, layout, standardized_advantages,
                    stops_bootstrapping, tf1_adam_step, zeroes_chunk_end)
from .specs import ExperimentSpec


def mlp(sizes: tuple[int, ...], activation: nn.Module,
        activate_output: bool = False) -> nn.Sequential:
    """Dense layers sizes[0] -> ... -> sizes[-1], ``activation`` between them
    (and after the last, if asked)."""
    layers: list[nn.Module] = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(fan_in, fan_out), activation]
    return nn.Sequential(*(layers if activate_output else layers[:-1]))


class ActorCritic(nn.Module):
    """The actor's logits and the critic's V(s): logits = actor_head(trunk(s)),
    V(s) = critic_head(trunk(s)), in the layout of :func:`acteach.rules.layout`
    (an absent part is the identity)."""

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__()
        activation = {
            "relu": nn.ReLU(), "tanh": nn.Tanh(),
            "leaky_relu": nn.LeakyReLU(spec.quirks.leaky_relu_slope)}[spec.activation]
        trunk, actor, critic, activate_trunk = layout(spec)
        self.trunk = mlp(trunk, activation, activate_trunk) if trunk else nn.Identity()
        self.actor_head = mlp(actor, activation) if actor else nn.Identity()
        self.critic_head = mlp(critic, activation)

    def logits(self, obs: Tensor) -> Tensor:
        """pi(.|s) = softmax(logits)."""
        return self.actor_head(self.trunk(obs))

    def value(self, obs: Tensor) -> Tensor:
        return self.critic_head(self.trunk(obs)).squeeze(-1)

    def layers(self, *parts: nn.Module) -> list[nn.Linear]:
        """The dense layers of ``parts``, by default in the engine's order:
        actor head, trunk, critic head."""
        return [layer for part in parts or (self.actor_head, self.trunk, self.critic_head)
                for layer in part.modules() if isinstance(layer, nn.Linear)]


@torch.no_grad()
def initialize(agent: ActorCritic, init: str, generator: torch.Generator) -> None:
    """TF1's kernels (:func:`acteach.rules.initialize_kernel`) and zero biases, trunk
    first, as the engine draws them. TF's kernel is (fan_in, fan_out),
    ``nn.Linear.weight`` its transpose."""
    for layer in agent.layers(agent.trunk, agent.actor_head, agent.critic_head):
        kernel = torch.empty(layer.in_features, layer.out_features)
        initialize_kernel(kernel, init, generator)
        layer.weight.copy_(kernel.T)
        layer.bias.zero_()


def flat_parameters(agent: ActorCritic) -> Tensor:
    """Every parameter in one vector, laid out as the engine lays out a run's: a parameter
    hash means the same."""
    return torch.cat([tensor.detach().reshape(-1) for layer in agent.layers()
                      for tensor in (layer.weight.T, layer.bias)])


class TF1Adam(torch.optim.Adam):
    """Adam as TensorFlow 1 computes it (:func:`acteach.rules.tf1_adam_step`): PyTorch's
    Adam with eps / sqrt(1 - beta2^t) in place of eps, which differs from it only where
    gradients are about that small."""

    @torch.no_grad()
    def step(self) -> None:
        for group in self.param_groups:
            for p in (p for p in group["params"] if p.grad is not None):
                state = self.state[p]
                if not state:
                    state.update(step=0, m=torch.zeros_like(p), v=torch.zeros_like(p))
                state["step"] += 1
                tf1_adam_step(p, p.grad, state["m"], state["v"], state["step"],
                              group["lr"], group["betas"], group["eps"])


def make_agent(spec: ExperimentSpec, seed: int) -> tuple[ActorCritic, TF1Adam, TF1Adam]:
    """The networks, initialised from the run's seed, and an Adam for the actor and one
    for the critic: a shared trunk is moved by both, each with its own Adam state."""
    agent = ActorCritic(spec)
    initialize(agent, spec.quirks.init, torch.Generator().manual_seed(network_seed(seed)))
    actor = [*agent.trunk.parameters(), *agent.actor_head.parameters()]
    critic = [*agent.trunk.parameters(), *agent.critic_head.parameters()]
    return agent, *(TF1Adam(parameters, lr=lr, eps=ADAM_EPSILON)
                    for parameters, lr in ((actor, spec.actor_lr),
                                           (critic, spec.critic_lr)))


def actor_loss(logits: Tensor, actions: Tensor, advantages: Tensor) -> Tensor:
    """L_actor = -mean_t log pi(a_t|s_t) A_t, the advantage held constant: its gradient is
    the policy gradient."""
    log_pi = torch.log_softmax(logits, -1).gather(-1, actions[:, None]).squeeze(-1)
    return -(log_pi * advantages.detach()).mean()


def critic_loss(values: Tensor, targets: Tensor) -> Tensor:
    """L_critic = mean_t (y_t - V(s_t))^2."""
    return (targets - values).square().mean()


@dataclass
class Batch:
    """Transitions (s_t, a_t, r_t, s_{t+1}), one row each. The bootstrap mask is 1.0
    where the target may use V(s_{t+1}) and 0.0 where the episode is taken to have ended;
    ``returns`` are Monte-Carlo targets G_t."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    bootstrap_mask: Tensor
    returns: Tensor | None = None


def two_input_critic_loss(agent: ActorCritic, batch: Batch, gamma: float,
                          residual: bool) -> Tensor:
    """The critic evaluated on s_t and s_{t+1} at once:
    L = mean_t (r_t + gamma V(s_{t+1}) - V(s_t))^2. With ``residual`` the gradient flows
    through V(s_{t+1}) too (the 2019 OSTWO-H); otherwise V(s_{t+1}) is a constant."""
    both = agent.value(torch.cat((batch.obs, batch.next_obs)))
    values, next_values = both[:len(batch.obs)], both[len(batch.obs):]
    next_values = next_values if residual else next_values.detach()
    return critic_loss(values, bootstrap_targets(batch.rewards, next_values,
                                                 batch.bootstrap_mask, gamma))


class Transition(NamedTuple):
    """One step: s_t, a_t, r_t, s_{t+1}, and whether the episode ended there by a fall
    or the time limit."""

    obs: np.ndarray
    action: int
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool


def make_env(spec: ExperimentSpec) -> gym.Env:
    # gymnasium finds v0 out of date
    with warnings.catch_warnings(action="ignore", category=DeprecationWarning):
        return gym.make(spec.env_id)


def run_episode(env: gym.Env, agent: ActorCritic, seed: int,
                number: int) -> Iterator[Transition]:
    """Episode ``number`` of run ``seed``, one transition at a time; each a_t ~ pi(.|s_t)
    comes from the agent as it is at that step (the online agent learns between steps):
    the first action whose cumulative probability exceeds the step's uniform number."""
    reset_seed, uniforms = episode_streams(seed, number, env.spec.max_episode_steps)
    obs, _ = env.reset(seed=reset_seed)
    for uniform in uniforms:
        with torch.no_grad():
            probabilities = torch.softmax(
                agent.logits(torch.from_numpy(obs)), -1).tolist()
        action = sample_action(probabilities, float(uniform))
        next_obs, reward, terminated, truncated, _ = env.step(action)
        yield Transition(obs, action, float(reward), next_obs, terminated, truncated)
        if terminated or truncated:
            return
        obs = next_obs


def make_batch(transitions: list[Transition], spec: ExperimentSpec,
               returns: list[float] | None = None) -> Batch:
    """The transitions as tensors, with their bootstrap mask."""
    return Batch(obs=torch.from_numpy(np.stack([t.obs for t in transitions])),
                 actions=torch.tensor([t.action for t in transitions]),
                 rewards=torch.tensor([t.reward for t in transitions],
                                      dtype=torch.float32),
                 next_obs=torch.from_numpy(np.stack([t.next_obs for t in transitions])),
                 bootstrap_mask=torch.tensor(
                     [float(not stops_bootstrapping(spec, t.terminated, t.truncated))
                      for t in transitions]),
                 returns=(None if returns is None
                          else torch.tensor(returns, dtype=torch.float32)))


def collect_batch(env: gym.Env, agent: ActorCritic, spec: ExperimentSpec, seed: int,
                  first_episode: int) -> tuple[Batch, list[list[Transition]]]:
    """Whole episodes, numbered from ``first_episode``, until they hold ``batch_size``
    transitions; the episodes.

    Monte-Carlo targets are computed on whole episodes; then (``quirks.cut_last_episode``)
    the last episode is cut so that the batch holds exactly ``batch_size`` transitions,
    with the targets of the whole episode.
    """
    episodes: list[list[Transition]] = []
    while sum(map(len, episodes)) < spec.batch_size:
        episodes.append(
            list(run_episode(env, agent, seed, first_episode + len(episodes))))
    transitions = [transition for episode in episodes for transition in episode]
    gamma = spec.gamma if spec.discounted else 1.0
    returns = [g for episode in episodes
               for g in reward_to_go_elementwise([t.reward for t in episode], gamma)]
    if spec.quirks.cut_last_episode:
        transitions, returns = transitions[:spec.batch_size], returns[:spec.batch_size]
    return make_batch(transitions, spec,
                      returns if spec.target == "monte_carlo" else None), episodes


def online_chunk(transitions: list[Transition], spec: ExperimentSpec) -> Batch:
    """The online agent's steps since its last update. The 2019 bootstrap agent
    (``zero_bootstrap_at_chunk_end``) took V(s_{t+1}) as 0 for a chunk's last transition,
    also where the chunk ended mid-episode."""
    batch = make_batch(transitions, spec)
    if zeroes_chunk_end(spec):
        batch.bootstrap_mask[-1] = 0.0
    return batch


def critic_targets(agent: ActorCritic, batch: Batch, spec: ExperimentSpec) -> Tensor:
    """y_t: the Monte-Carlo return G_t, or the bootstrap target r_t + gamma V(s_{t+1})
    from the current critic."""
    if spec.target == "monte_carlo":
        return batch.returns
    return bootstrap_targets(batch.rewards, agent.value(batch.next_obs),
                             batch.bootstrap_mask, spec.gamma)


def adam_step(optimizer: TF1Adam, loss: Tensor) -> Tensor:
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.detach()


def step_actor(agent: ActorCritic, optimizer: TF1Adam, batch: Batch, advantages: Tensor,
               spec: ExperimentSpec) -> Tensor:
    """One Adam step on L_actor; returns the loss before the step."""
    if spec.quirks.normalize_advantage:
        advantages = standardized_advantages(
            advantages, torch.full_like(advantages, 1.0 / len(advantages)))
    return adam_step(optimizer,
                     actor_loss(agent.logits(batch.obs), batch.actions, advantages))


def fit_critic(agent: ActorCritic, optimizer: TF1Adam, batch: Batch, targets: Tensor,
               spec: ExperimentSpec) -> None:
    """``critic_steps`` Adam steps on the critic loss; the targets stay fixed unless
    ``quirks.refresh_targets``."""
    for step in range(spec.critic_steps):
        if spec.target == "two_input":
            adam_step(optimizer, two_input_critic_loss(agent, batch, spec.gamma,
                                                       spec.quirks.residual_gradient))
            continue
        if step > 0 and spec.quirks.refresh_targets:
            with torch.no_grad():
                targets = critic_targets(agent, batch, spec)
        adam_step(optimizer, critic_loss(agent.value(batch.obs), targets))


def update(agent: ActorCritic, actor_optimizer: TF1Adam, critic_optimizer: TF1Adam,
           batch: Batch, spec: ExperimentSpec) -> tuple[float, float]:
    """One actor step and ``critic_steps`` critic steps on one batch; returns both losses
    measured before them.

    ``actor_first`` (2019 batch and online agents): the actor's advantage uses the critic
    that saw the batch collected, then the critic is fitted. ``critic_first`` (2019
    two-input agent): the critic is fitted first, and the actor's advantage uses
    the fitted critic.
    """
    with torch.no_grad():
        targets = critic_targets(agent, batch, spec)
        advantages = advantage(targets, agent.value(batch.obs))
        logged_critic_loss = advantages.square().mean()
    if spec.quirks.update_order == "actor_first":
        logged_actor_loss = step_actor(agent, actor_optimizer, batch, advantages, spec)
        fit_critic(agent, critic_optimizer, batch, targets, spec)
    else:
        with torch.no_grad():
            logged_actor_loss = actor_loss(agent.logits(batch.obs),
                                           batch.actions, advantages)
        fit_critic(agent, critic_optimizer, batch, targets, spec)
        with torch.no_grad():
            advantages = advantage(critic_targets(agent, batch, spec),
                                   agent.value(batch.obs))
        step_actor(agent, actor_optimizer, batch, advantages, spec)
    return logged_actor_loss.item(), logged_critic_loss.item()


def train_batch(spec: ExperimentSpec, seed: int) -> RunResult:
    """Essay Algorithm 1: collect a batch of whole episodes with the current policy,
    then learn from it once."""
    env, (agent, actor_optimizer, critic_optimizer), log = (
        make_env(spec), make_agent(spec, seed), RunLog(spec, seed))
    played, running = 0, True
    while running:
        # 1. run the policy
        batch, episodes = collect_batch(env, agent, spec, seed, first_episode=played)
        played += len(episodes)
        # 2.-5. evaluate A, improve pi, fit V (in the order of quirks.update_order)
        actor_loss, critic_loss = update(agent, actor_optimizer, critic_optimizer,
                                         batch, spec)
        running = log.epoch([sum(t.reward for t in episode) for episode in episodes],
                            actor_loss, critic_loss, steps=sum(map(len, episodes)))
    log.finish(flat_parameters(agent).numpy())
    return log.result()


def train_online(spec: ExperimentSpec, seed: int) -> RunResult:
    """Essay Algorithm 2: learn while acting, from every ``batch_size`` steps and at every
    episode's end. An epoch is ``stage_size`` episodes, a unit of logging only."""
    env, (agent, actor_optimizer, critic_optimizer), log = (
        make_env(spec), make_agent(spec, seed), RunLog(spec, seed))
    played, running = 0, True
    while running:
        returns, losses, steps = [], [], 0
        for _ in range(spec.stage_size):
            episode, chunk_start = [], 0
            # 1. take one step
            for transition in run_episode(env, agent, seed, played):
                episode.append(transition)
                if (len(episode) - chunk_start == spec.batch_size or transition.terminated
                        or transition.truncated):
                    chunk = online_chunk(episode[chunk_start:], spec)
                    # 2.-5. evaluate A, improve pi, fit V (as in train_batch)
                    losses.append(update(agent, actor_optimizer, critic_optimizer,
                                         chunk, spec))
                    chunk_start = len(episode)
            returns.append(sum(t.reward for t in episode))
            steps += len(episode)
            played += 1
        # the epoch logs its updates' mean losses
        actor_loss, critic_loss = (sum(column) / len(losses) for column in zip(*losses))
        running = log.epoch(returns, actor_loss, critic_loss, steps)
    log.finish(flat_parameters(agent).numpy())
    return log.result()


def train(spec: ExperimentSpec, seed: int) -> RunResult:
    """One run of ``spec`` with ``seed``: what the engine computes for that seed,
    one step at a time."""
    set_training_threads()
    return (train_batch if spec.algorithm == "batch" else train_online)(spec, seed)

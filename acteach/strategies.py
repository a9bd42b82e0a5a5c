"""The essay's six data-handling strategies: what is collected, and how the advantage is
computed from it.

| # | collected data                  | advantage                                   |
|---|---------------------------------|---------------------------------------------|
| 1 | (r_t, s_t, s_{t+1}) per step    | r_t + gamma V(s_{t+1}) - V(s_t)             |
| 2 | (r_t, V_t, V_{t+1}) per step    | r_t + gamma V_{t+1} - V_t                   |
| 3 | (Q_t, s_t) per step             | Q_t - V(s_t)                                |
| 4 | r_{0:T}, s_{0:T+1} arrays       | r[t] + gamma V(s[t+1]) - V(s[t])            |
| 5 | r_{0:T}, V_{0:T+1} arrays       | r[t] + gamma V[t+1] - V[t]                  |
| 6 | Q_{0:T}, s_{0:T} arrays         | Q[t] - V(s[t])                              |

Strategies 1-3 keep one record per step and compute element-wise; 4-6 keep
whole-trajectory arrays and compute on tensors. ``critic`` maps a tensor of states to a
tensor of values; ``bootstrap_mask`` is 1 where V(s_{t+1}) counts and 0 where the episode
ended. Given the same critic and Q = r + gamma V(s'), all six return the same advantages.
The engine's bootstrap agents keep strategy 1's data (every row carries s_{t+1}, since
a block strings episodes together) and compute on it as strategy 4 does; its Monte-Carlo
agents use strategy 6.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor

from .returns import (advantage, advantage_elementwise, bootstrap_targets,
                      bootstrap_targets_elementwise)

Critic = Callable[[Tensor], Tensor]


def advantage_from_transitions(transitions: Sequence[tuple[float, Tensor, Tensor, bool]],
                               critic: Critic, gamma: float) -> list[float]:
    """Strategy 1: records (r_t, s_t, s_{t+1}, bootstrap_t); the critic evaluates s_t
    and s_{t+1} per record."""
    values, next_values = [], []
    for _, state, next_state, _ in transitions:
        value, next_value = critic(torch.stack((state, next_state))).tolist()
        values.append(value)
        next_values.append(next_value)
    rewards = [reward for reward, *_ in transitions]
    bootstrap_mask = [bootstrap for *_, bootstrap in transitions]
    return advantage_elementwise(
        bootstrap_targets_elementwise(rewards, next_values, bootstrap_mask, gamma),
        values)


def advantage_from_stored_values(records: Sequence[tuple[float, float, float]],
                                 gamma: float) -> list[float]:
    """Strategy 2: records (r_t, V_t, V_{t+1}) with the values stored while acting
    (V_{t+1} = 0 at an end)."""
    rewards, values, next_values = (list(column) for column in zip(*records))
    return advantage_elementwise(
        bootstrap_targets_elementwise(rewards, next_values, [True] * len(records), gamma),
        values)


def advantage_from_targets(records: Sequence[tuple[float, Tensor]],
                           critic: Critic) -> list[float]:
    """Strategy 3: records (Q_t, s_t), the action-value estimate Q_t
    computed beforehand."""
    targets = [target for target, _ in records]
    values = [critic(state[None]).item() for _, state in records]
    return advantage_elementwise(targets, values)


def advantage_from_trajectory_states(rewards: Tensor, states: Tensor,
                                     bootstrap_mask: Tensor, critic: Critic,
                                     gamma: float) -> Tensor:
    """Strategy 4: arrays r[0:T] and s[0:T+1] (with the final next state); one critic pass
    over all states."""
    values = critic(states)
    return advantage(
        bootstrap_targets(rewards, values[1:], bootstrap_mask, gamma), values[:-1])


def advantage_from_trajectory_values(rewards: Tensor, values: Tensor,
                                     bootstrap_mask: Tensor, gamma: float) -> Tensor:
    """Strategy 5: arrays r[0:T] and V[0:T+1] stored while acting (what n-step and GAE
    variants build on)."""
    return advantage(
        bootstrap_targets(rewards, values[1:], bootstrap_mask, gamma), values[:-1])


def advantage_from_trajectory_targets(targets: Tensor, states: Tensor,
                                      critic: Critic) -> Tensor:
    """Strategy 6: arrays Q[0:T] and s[0:T]."""
    return advantage(targets, critic(states))

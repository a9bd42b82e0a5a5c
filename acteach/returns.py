"""Returns, critic targets and the advantage: the quantities the book derives,
each in two forms.

``*_elementwise`` functions are plain loops over Python floats, written the way
the equations read. The functions without the suffix compute the same quantity on whole
tensors; both agents train with those. Tests check that both forms agree.

Notation (Sutton & Barto): rewards r_t of one episode t = 0..T-1, discount gamma,
critic V.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import torch
from torch import Tensor

from .matmul import matmul


def reward_to_go_elementwise(rewards: Sequence[float], gamma: float = 1.0) -> list[float]:
    """G_t = sum_{k=t}^{T-1} gamma^(k-t) r_k for every t, by the backward recursion
    G_t = r_t + gamma G_{t+1}."""
    returns = [0.0] * len(rewards)
    following = 0.0
    for t in reversed(range(len(rewards))):
        following = rewards[t] + gamma * following
        returns[t] = following
    return returns


def reward_to_go(rewards: Tensor, gamma: float = 1.0) -> Tensor:
    """G = D r, with the discount matrix D[t, k] = gamma^(k-t) for k >= t and 0 below
    the diagonal.

    One matrix-vector product instead of a loop (:func:`acteach.matmul.matmul`);
    computed in float64 and returned in ``rewards``' dtype. ``rewards`` is one episode,
    a 1-D tensor.
    """
    if rewards.dim() != 1:
        raise ValueError("rewards must be a 1-D tensor (one episode), got shape "
                         f"{tuple(rewards.shape)}")
    length = rewards.shape[0]
    discounts = _discount_matrix(float(gamma), _capacity(length))[:length, :length]
    column = rewards.to(torch.float64).numpy()[:, None]
    return torch.from_numpy(matmul(discounts.numpy(), column)[:, 0]).to(rewards.dtype)


def monte_carlo_targets_elementwise(rewards: Sequence[float], gamma: float,
                                    discounted: bool) -> list[float]:
    """Monte-Carlo critic targets y_t = G_t: the discounted or the plain reward-to-go
    of a whole episode."""
    return reward_to_go_elementwise(rewards, gamma if discounted else 1.0)


def monte_carlo_targets(rewards: Tensor, gamma: float, discounted: bool) -> Tensor:
    """On tensors: :func:`monte_carlo_targets_elementwise`."""
    return reward_to_go(rewards, gamma if discounted else 1.0)


def bootstrap_targets_elementwise(rewards: Sequence[float], next_values: Sequence[float],
                                  bootstrap_mask: Sequence[bool],
                                  gamma: float) -> list[float]:
    """Bootstrap (one-step TD) targets y_t = r_t + gamma V(s_{t+1}), and y_t = r_t where
    V(s_{t+1}) is taken as 0."""
    return [reward + (gamma * value if bootstrap else 0.0)
            for reward, value, bootstrap in zip(rewards, next_values,
                                                bootstrap_mask, strict=True)]


def bootstrap_targets(rewards: Tensor, next_values: Tensor, bootstrap_mask: Tensor,
                      gamma: float) -> Tensor:
    """On tensors: :func:`bootstrap_targets_elementwise`; the mask is 1.0 where
    V(s_{t+1}) counts."""
    return rewards + gamma * bootstrap_mask * next_values


def advantage_elementwise(targets: Sequence[float],
                          values: Sequence[float]) -> list[float]:
    """A_t = y_t - V(s_t): how much better the sampled action did than the
    critic expected."""
    return [target - value for target, value in zip(targets, values, strict=True)]


def advantage(targets: Tensor, values: Tensor) -> Tensor:
    """On tensors: :func:`advantage_elementwise`."""
    return targets - values


def _capacity(length: int) -> int:
    """Discount matrices are cached at a few sizes; any episode uses the top-left block
    of the next one."""
    capacity = 256
    while capacity < length:
        capacity *= 2
    return capacity


@lru_cache(maxsize=16)
def _discount_matrix(gamma: float, size: int) -> Tensor:
    steps = torch.arange(size, dtype=torch.float64)
    lag = steps[None, :] - steps[:, None]
    return torch.where(lag >= 0,
                       torch.tensor(gamma, dtype=torch.float64) ** lag.clamp(min=0), 0.0)

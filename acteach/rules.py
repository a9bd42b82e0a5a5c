"""The rules both agents follow, each stated once.

The readable agent (:mod:`acteach.a2c`, one run, ``torch.nn`` and autograd) and the engine
(:mod:`acteach.networks`, :mod:`acteach.collection`, :mod:`acteach.algorithms`: many runs
side by side, hand-written gradients) compute the same algorithm in two ways. What the
algorithm is, and where the 2019 code departs from the textbook, is decided here, by pure
functions that take one run's numbers or a ``(lanes, rows)`` block alike: the network
layout, TF1's kernel initialisation, where V(s_{t+1}) counts as 0, the standardised
advantage and TF1's Adam update. Each agent only calls them, so a change of rule reaches
both, and the tests that hold the agents equal test only how each computes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

from .envs import ACTION_COUNT, OBSERVATION_SIZE
from .specs import ExperimentSpec

Sizes = tuple[int, ...]


class Layout(NamedTuple):
    """The dense layers of an agent, as ``(fan_in, ..., fan_out)`` sizes:
    logits = actor(trunk(s)), V(s) = critic(trunk(s)). A part that is ``None`` is absent
    (the identity)."""

    trunk: Sizes | None
    actor: Sizes | None
    critic: Sizes
    activate_trunk: bool
    """Whether the trunk's output is activated: it is when further layers read it, except
    in the 2019 shared network, whose trunk ends in the linear logits themselves."""


def layout(spec: ExperimentSpec, observation_size: int = OBSERVATION_SIZE,
           action_count: int = ACTION_COUNT) -> Layout:
    """The layers of ``spec.network``: ``split``, two separate networks; ``shared_lower``,
    the first hidden layer shared; ``shared``, the whole policy network shared, the value
    one linear unit on its logits (2019, ``quirks.value_head="logits"``) or on its last
    hidden layer (``"hidden"``)."""
    s, a, hidden = observation_size, action_count, tuple(spec.hidden)
    if spec.network == "split":
        return Layout(None, (s, *hidden, a), (s, *hidden, 1), True)
    if spec.network == "shared_lower":
        return Layout((s, hidden[0]), (*hidden, a), (*hidden, 1), True)
    if spec.quirks.value_head == "logits":
        return Layout((s, *hidden, a), None, (a, 1), False)
    return Layout((s, *hidden), (hidden[-1], a), (hidden[-1], 1), True)


TRUNCATED_NORMAL_STD = 0.87962566103423978
"""The standard deviation of a unit normal cut at +-2 standard deviations: TF1's
``he_normal`` divides by it so that the truncated draws keep He's variance."""


@torch.no_grad()
def initialize_kernel(kernel: Tensor, init: str, generator: torch.Generator) -> None:
    """Overwrite a ``(fan_in, fan_out)`` kernel, TF's shape, with ``quirks.init``:
    Glorot-uniform (TF1 ``dense``'s default) or TF1's truncated He-normal. Drawn in TF's
    shape, a kernel takes the generator's numbers in TF's order."""
    if init == "glorot_uniform":
        torch.nn.init.xavier_uniform_(kernel, generator=generator)
    else:
        std = math.sqrt(2.0 / kernel.shape[0]) / TRUNCATED_NORMAL_STD
        torch.nn.init.trunc_normal_(kernel, 0.0, std, -2 * std, 2 * std,
                                    generator=generator)


def stops_bootstrapping(spec: ExperimentSpec, terminated, truncated):
    """Whether an episode's last transition takes V(s_{t+1}) as 0, by ``quirks.terminal``:
    after a fall or the time limit (2019, ``"done"``), after a fall only
    (``"terminated"``), or never (the 2019 two-input agent); for one pair of flags or
    arrays of them."""
    if spec.quirks.terminal == "done":
        return terminated | truncated
    if spec.quirks.terminal == "terminated":
        return terminated
    return terminated & False  # "never": False, for one flag or for each of an array


def zeroes_chunk_end(spec: ExperimentSpec) -> bool:
    """Whether an online chunk's last transition takes V(s_{t+1}) as 0 even where the
    chunk ends mid-episode: the 2019 bootstrap agent's rule
    (``quirks.zero_bootstrap_at_chunk_end``)."""
    return spec.target == "bootstrap" and spec.quirks.zero_bootstrap_at_chunk_end


ADVANTAGE_EPSILON = 1e-8
"""Added to the advantages' standard deviation before dividing by it."""


def standardized_advantages(advantages: Tensor, row_weights: Tensor) -> Tensor:
    """(A_t - mean A) / (std A + epsilon) over the last axis
    (``quirks.normalize_advantage``). The row weights are 1/n on a block's n real rows
    and 0 on padding, so the mean and the (population) standard deviation are each
    lane's own."""
    mean = (advantages * row_weights).sum(-1, keepdim=True)
    spread = ((advantages - mean) ** 2 * row_weights).sum(-1, keepdim=True).sqrt()
    return (advantages - mean) / (spread + ADVANTAGE_EPSILON)


ADAM_BETAS = (0.9, 0.999)
ADAM_EPSILON = 1e-8
"""TF1's and PyTorch's defaults, which the 2019 code kept."""


def tf1_adam_step(parameters: Tensor, gradients: Tensor, m: Tensor, v: Tensor, step: int,
                  lr: float, betas: tuple[float, float] = ADAM_BETAS,
                  epsilon: float = ADAM_EPSILON, *, operands: tuple | None = None,
                  scratch: Tensor | None = None) -> None:
    """Adam's ``step``-th update as TensorFlow 1 computes it, in place:
    theta <- theta - lr_t m / (sqrt(v) + eps),
    lr_t = lr sqrt(1 - beta2^t) / (1 - beta1^t).

    TF1 adds epsilon before the bias correction, PyTorch after it. ``operands`` may give
    beta1, beta2 and epsilon as tensors made once (the same float32 values; a Python
    number is converted on every call) and ``scratch`` a tensor for sqrt(v).
    """
    beta1, beta2 = betas
    lr_t = lr * math.sqrt(1.0 - beta2 ** step) / (1.0 - beta1 ** step)
    decay1, decay2, eps = operands or (beta1, beta2, epsilon)
    m.mul_(decay1).add_(gradients, alpha=1.0 - beta1)
    v.mul_(decay2).addcmul_(gradients, gradients, value=1.0 - beta2)
    denominator = torch.sqrt(v, out=scratch).add_(eps)
    parameters.addcdiv_(m, denominator, value=-lr_t)

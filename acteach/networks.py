"""Actor and critic networks, their gradients, and TensorFlow 1's Adam.

Gradients are written out by hand (backpropagation through a few dense layers) rather
than left to autograd: for networks this small, autograd's fixed cost per backward call is
larger than the arithmetic, and online actor-critic calls it every few environment steps.
The tests check every gradient here against autograd.

All parameters of one agent live in one flat float32 vector laid out
``[actor head | trunk | critic head]``. The actor's optimiser owns the contiguous slice
``actor head + trunk``, the critic's owns ``trunk + critic head``, so a shared trunk
is moved by both, each with its own Adam state, as in the 2019 code (2019 behaviour:
see the appendix *What the 2019 code did*).

Several runs train side by side, one *lane* each: every tensor has a leading lane
axis and a layer is a batched matrix product. The flat vector holds each layer's
``(lanes, fan_in, fan_out)`` block in turn, so every weight is one contiguous tensor
and each optimiser still owns one contiguous slice. Lanes never mix: lane i's numbers
depend on lane i's data alone, whatever the other lanes hold and however many there
are (tests check this bit for bit), so one call does the arithmetic of several runs for
the interpreter overhead of one. Row weights ``w`` (``1/n`` on real rows, 0 on padding)
turn sums into per-lane means over blocks of unequal length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from .matmul import matmul
from .rules import (ADAM_BETAS, ADAM_EPSILON, initialize_kernel, layout,
                    tf1_adam_step)
from .specs import ExperimentSpec


class ActivationFunction:
    """A hidden-layer nonlinearity and its derivative, the latter expressed through
    the layer's output.

    Both work in place, on tensors the layer has just made: the same numbers without
    allocating and streaming through a second copy of a (lanes, rows, width) block.
    """

    def __init__(self, name: str, leaky_relu_slope: float = 0.2) -> None:
        self.name = name
        self.slope = leaky_relu_slope

    def forward_(self, z: Tensor) -> Tensor:
        """The activation of the pre-activation ``z``, written over it."""
        if self.name == "relu":
            return torch.relu_(z)
        if self.name == "tanh":
            return torch.tanh_(z)
        return torch.nn.functional.leaky_relu_(z, self.slope)

    def backward_(self, d_out: Tensor, out: Tensor) -> Tensor:
        """dLoss/dz from dLoss/dout and the layer's output ``out``, written
        over ``d_out``."""
        if self.name == "relu":
            return torch.ops.aten.threshold_backward.grad_input(d_out, out, 0,
                                                                grad_input=d_out)
        if self.name == "tanh":
            return torch.ops.aten.tanh_backward.grad_input(d_out, out, grad_input=d_out)
        return torch.ops.aten.leaky_relu_backward.grad_input(d_out, out, self.slope, True,
                                                             grad_input=d_out)


class MLP:
    """Dense layers ``sizes[0] -> ... -> sizes[-1]``, one set per lane, on views of a flat
    parameter vector.

    Hidden layers use ``activation``; the last layer is linear unless ``activate_output``
    (a trunk whose output feeds further layers).
    """

    def __init__(self, sizes: Sequence[int], activation: ActivationFunction,
                 activate_output: bool, parameters: Tensor, gradients: Tensor,
                 lanes: int) -> None:
        self.sizes = tuple(sizes)
        self.activation = activation
        self.activate_output = activate_output
        self.weights: list[Tensor] = []
        self.biases: list[Tensor] = []
        self.weight_grads: list[Tensor] = []
        self.bias_grads: list[Tensor] = []
        offset = 0
        for fan_in, fan_out in zip(self.sizes[:-1], self.sizes[1:]):
            for store, grads, shape in (
                    (self.weights, self.weight_grads, (lanes, fan_in, fan_out)),
                    (self.biases, self.bias_grads, (lanes, 1, fan_out))):
                count = math.prod(shape)
                store.append(parameters[offset:offset + count].view(shape))
                grads.append(gradients[offset:offset + count].view(shape))
                offset += count
        if offset != parameters.numel():
            raise ValueError(f"MLP{self.sizes} needs {offset} parameters, "
                             f"got a slice of {parameters.numel()}")
        self._view_as_arrays()

    def _view_as_arrays(self) -> None:
        # The products go through numpy (acteach.matmul), on arrays that share
        # the tensors' memory: made once, they see every in-place update.
        self._weight_arrays = [weight.detach().numpy() for weight in self.weights]
        self._transposed_weight_arrays = [weight.transpose(0, 2, 1)
                                          for weight in self._weight_arrays]
        self._weight_grad_arrays = [grads.numpy() for grads in self.weight_grads]

    def __getstate__(self) -> dict:
        # A copy of the arrays would no longer share the copied tensors' memory:
        # they are made anew instead.
        return {name: value for name, value in vars(self).items()
                if not name.endswith("_arrays")}

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self._view_as_arrays()

    @staticmethod
    def parameter_count(sizes: Sequence[int]) -> int:
        return sum(fan_in * fan_out + fan_out
                   for fan_in, fan_out in zip(sizes[:-1], sizes[1:]))

    def initialize(self, lane: int, init: str, generator: torch.Generator) -> None:
        """Lane ``lane``'s kernels by TF1's rule
        (:func:`~acteach.rules.initialize_kernel`), its biases 0."""
        for weight, bias in zip(self.weights, self.biases):
            initialize_kernel(weight[lane], init, generator)
            bias[lane].zero_()

    def forward(self, x: Tensor) -> tuple[Tensor, list[np.ndarray]]:
        """The output ``(lanes, rows, sizes[-1])``, and the inputs of every layer (what
        :meth:`backward` needs)."""
        inputs = []
        last = len(self.weights) - 1
        layer_input, output = x.numpy(), x
        for index, (weight, bias) in enumerate(zip(self._weight_arrays, self.biases)):
            inputs.append(layer_input)
            layer_input = matmul(layer_input, weight)
            # in place: layer_input holds the same numbers
            output = torch.from_numpy(layer_input).add_(bias)
            if index < last or self.activate_output:
                self.activation.forward_(output)
        inputs.append(layer_input)
        return output, inputs

    def backward(self, inputs: list[np.ndarray], d_out: Tensor,
                 need_input_grad: bool) -> Tensor | None:
        """Write dLoss/dparameters into the gradient views; return dLoss/dinput when
        asked. ``d_out`` is used up."""
        d = d_out
        last = len(self.weights) - 1
        for index in range(last, -1, -1):
            if index < last or self.activate_output:
                d = self.activation.backward_(d, torch.from_numpy(inputs[index + 1]))
            d_array = d.numpy()
            matmul(inputs[index].transpose(0, 2, 1), d_array,
                   out=self._weight_grad_arrays[index])
            torch.sum(d, 1, keepdim=True, out=self.bias_grads[index])
            if index > 0 or need_input_grad:
                d = torch.from_numpy(
                    matmul(d_array, self._transposed_weight_arrays[index]))
        return d if need_input_grad else None


class ActorCritic:
    """The actor pi(a|s) (logits) and the critic V(s) of one agent, every lane's, in the
    layout of :func:`~acteach.rules.layout`."""

    def __init__(self, spec: ExperimentSpec, observation_size: int, action_count: int,
                 seeds: Sequence[int]) -> None:
        activation = ActivationFunction(spec.activation, spec.quirks.leaky_relu_slope)
        trunk, actor, critic, activate_trunk = layout(spec, observation_size,
                                                      action_count)
        lanes = len(seeds)
        counts = [lanes * MLP.parameter_count(sizes) if sizes else 0
                  for sizes in (actor, trunk, critic)]
        self.parameters = torch.zeros(sum(counts))
        self.gradients = torch.zeros(sum(counts))
        bounds = [0, counts[0], counts[0] + counts[1], sum(counts)]
        parts = [
            MLP(sizes, activation, activate_output=activates,
                parameters=self.parameters[start:stop],
                gradients=self.gradients[start:stop], lanes=lanes) if sizes else None
            for sizes, activates, start, stop in zip((actor, trunk, critic),
                                                     (False, activate_trunk, False),
                                                     bounds[:-1], bounds[1:])
        ]
        self.actor_head, self.trunk, self.critic_head = parts
        for lane, seed in enumerate(seeds):
            generator = torch.Generator().manual_seed(seed)
            for part in (self.trunk, self.actor_head, self.critic_head):
                if part is not None:
                    part.initialize(lane, spec.quirks.init, generator)
        self.actor_slice = slice(0, bounds[2])
        self.critic_slice = slice(bounds[1], bounds[3])

    def _blocks(self) -> list[Tensor]:
        """Every weight and bias, ``(lanes, ...)`` each, in the order of the
        flat vector."""
        return [tensor for part in (self.actor_head, self.trunk, self.critic_head)
                if part is not None
                for weight, bias in zip(part.weights, part.biases)
                for tensor in (weight, bias)]

    def _lane_views(self, flat: Tensor) -> list[Tensor]:
        """``flat`` (laid out like the parameters) cut into its blocks, each viewed
        as ``(lanes, block size)``."""
        views, offset = [], 0
        for block in self._blocks():
            views.append(flat[offset:offset + block.numel()].view(block.shape[0], -1))
            offset += block.numel()
        return views

    def by_lane(self, flat: Tensor) -> Tensor:
        """``(lanes, count)``: each lane's parameters (or gradients) as one vector.

        The vector is laid out [actor head | trunk | critic head]."""
        return torch.cat(self._lane_views(flat), 1)

    def select_lanes(self, flat: Tensor, lanes: Sequence[int]) -> Tensor:
        """``flat`` (laid out like the parameters) as it would be for a network
        of ``lanes`` only, in that order."""
        index = torch.tensor(list(lanes))
        return torch.cat([view[index].reshape(-1) for view in self._lane_views(flat)])

    def _features(self, obs: Tensor) -> tuple[Tensor, list[Tensor] | None]:
        return self.trunk.forward(obs) if self.trunk is not None else (obs, None)

    def _trunk_backward(self, cache: list[Tensor] | None, d_features: Tensor) -> None:
        if self.trunk is not None:
            self.trunk.backward(cache, d_features, need_input_grad=False)

    def _actor_forward(self, obs: Tensor) -> tuple[Tensor, list[Tensor] | None,
                                                   list[Tensor] | None]:
        features, trunk_cache = self._features(obs)
        if self.actor_head is None:
            return features, trunk_cache, None
        logits, head_cache = self.actor_head.forward(features)
        return logits, trunk_cache, head_cache

    def logits(self, obs: Tensor) -> Tensor:
        """Action logits ``(lanes, rows, actions)``; log pi(.|s) = log_softmax(logits)."""
        return self._actor_forward(obs)[0]

    def values(self, obs: Tensor) -> Tensor:
        """V(s), ``(lanes, rows)``."""
        features, _ = self._features(obs)
        return self.critic_head.forward(features)[0].squeeze(2)

    def policy_loss(self, obs: Tensor, actions: Tensor, advantages: Tensor,
                    row_weights: Tensor) -> Tensor:
        """L_actor = -sum_t w_t log pi(a_t|s_t) A_t per lane (the mean when w_t = 1/n),
        without its gradient."""
        return _policy_loss(torch.log_softmax(self.logits(obs), 2), actions,
                            advantages * row_weights)

    def policy_loss_backward(self, obs: Tensor, actions: Tensor, advantages: Tensor,
                             row_weights: Tensor) -> Tensor:
        """L_actor = -sum_t w_t log pi(a_t|s_t) A_t with A held constant; writes its
        gradient, returns it per lane.

        With p = softmax(logits), dL/dlogits_t = (p_t - onehot(a_t)) w_t A_t.
        """
        logits, trunk_cache, head_cache = self._actor_forward(obs)
        log_probs = torch.log_softmax(logits, 2)
        scaled = advantages * row_weights
        loss = _policy_loss(log_probs, actions, scaled)
        scaled = scaled[..., None]
        d_logits = (log_probs.exp_().mul_(scaled)
                    .scatter_add_(2, actions[..., None], -scaled))
        if self.actor_head is not None:
            d_features = self.actor_head.backward(head_cache, d_logits,
                                                  need_input_grad=self.trunk is not None)
        else:
            d_features = d_logits
        self._trunk_backward(trunk_cache, d_features)
        return loss

    def value_loss_backward(self, obs: Tensor, targets: Tensor,
                            row_weights: Tensor) -> Tensor:
        """L_critic = sum_t w_t (V(s_t) - y_t)^2 per lane with the targets y held
        constant; writes its gradient."""
        features, trunk_cache = self._features(obs)
        values, head_cache = self.critic_head.forward(features)
        errors = values.squeeze(2) - targets
        weighted = errors * row_weights
        loss = (weighted * errors).sum(1)
        d_features = self.critic_head.backward(head_cache, (2.0 * weighted)[..., None],
                                               need_input_grad=self.trunk is not None)
        self._trunk_backward(trunk_cache, d_features)
        return loss

    def td_loss_backward(self, obs: Tensor, next_obs: Tensor, rewards: Tensor,
                         bootstrap_mask: Tensor, row_weights: Tensor, gamma: float,
                         residual: bool) -> Tensor:
        """Two-input critic: L = sum_t w_t (r_t + gamma m_t V(s_{t+1}) - V(s_t))^2
        with the bootstrap mask m_t, both values from one forward pass.

        ``residual`` differentiates through V(s_{t+1}) too (the 2019 OSTWO-H); otherwise
        V(s_{t+1}) is a constant.
        """
        rows = obs.shape[1]
        features, trunk_cache = self._features(torch.cat((obs, next_obs), 1))
        values, head_cache = self.critic_head.forward(features)
        values = values.squeeze(2)
        scaled_next = gamma * bootstrap_mask
        errors = rewards + scaled_next * values[:, rows:] - values[:, :rows]
        weighted = errors * row_weights
        loss = (weighted * errors).sum(1)
        d_errors = 2.0 * weighted
        d_next = d_errors * scaled_next if residual else torch.zeros_like(d_errors)
        d_values = torch.cat((-d_errors, d_next), 1)[..., None]
        d_features = self.critic_head.backward(head_cache, d_values,
                                               need_input_grad=self.trunk is not None)
        self._trunk_backward(trunk_cache, d_features)
        return loss


def _policy_loss(log_probs: Tensor, actions: Tensor, scaled_advantages: Tensor) -> Tensor:
    chosen = log_probs.gather(2, actions[..., None]).squeeze(2)
    return -(chosen * scaled_advantages).sum(1)


class Adam:
    """TensorFlow 1's Adam (:func:`~acteach.rules.tf1_adam_step`) on a slice of the
    parameters, every lane stepping together."""

    def __init__(self, parameters: Tensor, gradients: Tensor, lr: float) -> None:
        self.parameters, self.gradients, self.lr = parameters, gradients, lr
        self.m = torch.zeros_like(parameters)
        self.v = torch.zeros_like(parameters)
        self._scratch = torch.empty_like(parameters)
        self._operands = tuple(torch.tensor(value, dtype=parameters.dtype)
                               for value in (*ADAM_BETAS, ADAM_EPSILON))
        self.steps = 0

    def step(self) -> None:
        self.steps += 1
        tf1_adam_step(self.parameters, self.gradients, self.m, self.v, self.steps,
                      self.lr, operands=self._operands, scratch=self._scratch)


def actor_optimizer(net: ActorCritic, spec: ExperimentSpec) -> Adam:
    return Adam(net.parameters[net.actor_slice], net.gradients[net.actor_slice],
                spec.actor_lr)


def critic_optimizer(net: ActorCritic, spec: ExperimentSpec) -> Adam:
    return Adam(net.parameters[net.critic_slice], net.gradients[net.critic_slice],
                spec.critic_lr)

import math

import numpy as np
import pytest
import torch

from acteach.envs import ACTION_COUNT, OBSERVATION_SIZE
from acteach.networks import MLP, ActorCritic, Adam
from acteach.rules import TRUNCATED_NORMAL_STD, layout, tf1_adam_step
from acteach.experiments import get_spec

LAYOUTS = {
    "split": get_spec("OSPL-A"),
    "shared (2019: value head on logits)": get_spec("OSHA-A"),
    "shared (value head on hidden layer)": get_spec("OSHA-A").replace(quirks={"value_head": "hidden"}),
    "shared_lower": get_spec("OSTWO-H-SL"),
    "shared leaky relu": get_spec("BSHA-A"),
}


class AutogradMLP(MLP):
    """The engine's layers with their products in torch, which autograd can differentiate (the engine's go
    through numpy)."""

    def forward(self, x):
        last = len(self.weights) - 1
        for index, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(bias, x, weight)
            if index < last or self.activate_output:
                x = self.activation.forward_(x)
        return x, None


def twin_with_autograd(net: ActorCritic) -> tuple[ActorCritic, torch.Tensor]:
    """The same network on a copy of its parameters that autograd tracks."""
    theta = net.parameters.detach().clone().requires_grad_(True)
    twin = object.__new__(ActorCritic)
    for name in ("actor_head", "trunk", "critic_head"):
        part = getattr(net, name)
        if part is None:
            setattr(twin, name, None)
            continue
        block = region(net, name)
        count = block.stop - block.start
        setattr(twin, name, AutogradMLP(part.sizes, part.activation, part.activate_output, theta[block],
                                        torch.zeros(count), lanes=LANES))
    return twin, theta


LANES = 3


def batch(net, count=7, seed=0):
    """Random data for each lane; lane 2 has only 4 real rows (the rest is padding with weight 0)."""
    generator = torch.Generator().manual_seed(seed)
    obs = torch.randn(LANES, count, OBSERVATION_SIZE, generator=generator)
    next_obs = torch.randn(LANES, count, OBSERVATION_SIZE, generator=generator)
    actions = torch.randint(0, ACTION_COUNT, (LANES, count), generator=generator)
    advantages = torch.randn(LANES, count, generator=generator)
    targets = torch.randn(LANES, count, generator=generator) * 5
    rewards = torch.ones(LANES, count)
    bootstrap_mask = (torch.rand(LANES, count, generator=generator) > 0.3).float()
    row_weights = torch.full((LANES, count), 1.0 / count)
    row_weights[2, 4:] = 0.0
    row_weights[2, :4] = 0.25
    return obs, next_obs, actions, advantages, targets, rewards, bootstrap_mask, row_weights


def make(spec, seed):
    return ActorCritic(spec, OBSERVATION_SIZE, ACTION_COUNT, seeds=[seed, seed + 10, seed + 20])


def region(net, name):
    part = getattr(net, name)
    if part is None:
        return slice(0, 0)
    start = part.weights[0].storage_offset()
    return slice(start, start + LANES * MLP.parameter_count(part.sizes))


def lane_mean(values, row_weights):
    return (values * row_weights).sum(1)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_policy_gradient_matches_autograd_and_reaches_only_the_actor(layout):
    net = make(LAYOUTS[layout], 1)
    obs, _, actions, advantages, *_, row_weights = batch(net)
    twin, theta = twin_with_autograd(net)
    chosen = (torch.log_softmax(twin.logits(obs), 2)
              .gather(2, actions[..., None]).squeeze(2))
    reference = -lane_mean(chosen * advantages, row_weights)
    expected, = torch.autograd.grad(reference.sum(), theta)
    net.gradients.zero_()
    loss = net.policy_loss_backward(obs, actions, advantages, row_weights)
    torch.testing.assert_close(loss, reference.detach(), rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(net.gradients, expected, rtol=1e-5, atol=1e-6)
    assert net.gradients[region(net, "critic_head")].eq(0).all()
    assert (net.by_lane(net.gradients).abs().sum(1) > 0).all()


@pytest.mark.parametrize("layout", LAYOUTS)
def test_value_gradient_matches_autograd_and_reaches_only_the_critic(layout):
    net = make(LAYOUTS[layout], 2)
    obs, _, _, _, targets, *_, row_weights = batch(net)
    twin, theta = twin_with_autograd(net)
    reference = lane_mean((twin.values(obs) - targets) ** 2, row_weights)
    expected, = torch.autograd.grad(reference.sum(), theta)
    net.gradients.zero_()
    loss = net.value_loss_backward(obs, targets, row_weights)
    torch.testing.assert_close(loss, reference.detach(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(net.gradients, expected, rtol=1e-5, atol=1e-6)
    assert net.gradients[region(net, "actor_head")].eq(0).all()


@pytest.mark.parametrize("residual", [True, False])
@pytest.mark.parametrize("layout", ["split", "shared_lower"])
def test_two_input_gradient_matches_autograd(layout, residual):
    spec = LAYOUTS[layout].replace(target="two_input")
    net = make(spec, 3)
    obs, next_obs, _, _, _, rewards, bootstrap_mask, row_weights = batch(net)
    twin, theta = twin_with_autograd(net)
    next_values = twin.values(next_obs)
    if not residual:
        next_values = next_values.detach()
    reference = lane_mean((rewards + 0.99 * bootstrap_mask * next_values - twin.values(obs)) ** 2, row_weights)
    expected, = torch.autograd.grad(reference.sum(), theta)
    net.gradients.zero_()
    loss = net.td_loss_backward(obs, next_obs, rewards, bootstrap_mask, row_weights, 0.99, residual=residual)
    torch.testing.assert_close(loss, reference.detach(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(net.gradients, expected, rtol=1e-5, atol=1e-6)


def test_residual_gradient_differs_from_semi_gradient():
    net = make(get_spec("OSTWO-H"), 3)
    obs, next_obs, _, _, _, rewards, bootstrap_mask, row_weights = batch(net)
    net.td_loss_backward(obs, next_obs, rewards, bootstrap_mask, row_weights, 0.99, residual=True)
    residual = net.gradients.clone()
    net.td_loss_backward(obs, next_obs, rewards, bootstrap_mask, row_weights, 0.99, residual=False)
    assert not torch.allclose(residual[net.critic_slice], net.gradients[net.critic_slice])


def test_padding_rows_do_not_change_a_lanes_gradient():
    spec = get_spec("OSPL-A")
    net = make(spec, 4)
    obs, _, actions, advantages, targets, *_, row_weights = batch(net)
    net.policy_loss_backward(obs, actions, advantages, row_weights)
    padded = net.by_lane(net.gradients)[2]
    obs[2, 4:] = 1e3  # garbage in the padding of lane 2
    actions[2, 4:] = 1 - actions[2, 4:]
    net.policy_loss_backward(obs, actions, advantages, row_weights)
    torch.testing.assert_close(net.by_lane(net.gradients)[2], padded, rtol=1e-6, atol=1e-7)


def test_a_lane_never_sees_another_lanes_data():
    spec = get_spec("OSHA-A")
    net = make(spec, 5)
    obs, _, actions, advantages, targets, *_, row_weights = batch(net)
    net.value_loss_backward(obs, targets, row_weights)
    first = net.by_lane(net.gradients)[0]
    obs[1:] = torch.nan  # poison every other lane
    net.value_loss_backward(obs, targets, row_weights)
    assert torch.equal(net.by_lane(net.gradients)[0], first)


def test_split_network_shares_nothing():
    net = make(get_spec("OSPL-A"), 0)
    assert net.trunk is None
    assert net.actor_slice.stop == net.critic_slice.start
    assert net.actor_head.sizes == (OBSERVATION_SIZE, 32, 32, ACTION_COUNT)
    assert net.critic_head.sizes == (OBSERVATION_SIZE, 32, 32, 1)


def test_shared_network_value_head_sits_on_the_logits():
    net = make(get_spec("OSHA-A"), 0)
    assert net.actor_head is None
    assert net.trunk.sizes == (OBSERVATION_SIZE, 32, 64, 256, ACTION_COUNT) and not net.trunk.activate_output
    assert net.critic_head.sizes == (ACTION_COUNT, 1)
    trunk = region(net, "trunk")
    # both optimisers own the whole trunk, logits layer included
    assert (net.actor_slice.start, net.actor_slice.stop) == (trunk.start, trunk.stop)
    assert net.critic_slice.start == trunk.start and net.critic_slice.stop == net.parameters.numel()


def test_shared_lower_network_shares_exactly_its_first_layer():
    net = make(get_spec("OSTWO-H-SL"), 0)
    assert net.trunk.sizes == (OBSERVATION_SIZE, 16) and net.trunk.activate_output
    assert net.actor_head.sizes == (16, 32, 32, ACTION_COUNT) and net.critic_head.sizes == (16, 32, 32, 1)
    count = net.parameters.numel()
    shared = set(range(count))
    actor = set(range(*net.actor_slice.indices(count)))
    critic = set(range(*net.critic_slice.indices(count)))
    trunk = region(net, "trunk")
    assert actor & critic == set(range(trunk.start, trunk.stop))
    assert trunk.stop - trunk.start == LANES * (OBSERVATION_SIZE * 16 + 16)
    assert actor | critic == shared


def test_critic_loss_moves_the_shared_logits_in_the_2019_shared_network():
    net = make(get_spec("OSHA-A"), 0)
    obs, _, _, _, targets, *_, row_weights = batch(net)
    net.gradients.zero_()
    net.value_loss_backward(obs, targets, row_weights)
    logits_layer = net.trunk.weight_grads[-1]
    assert (logits_layer.abs().sum((1, 2)) > 0).all()


def test_glorot_uniform_initialisation():
    net = make(get_spec("OSPL3L-A"), 0)
    for part in (net.actor_head, net.critic_head):
        for weight, bias in zip(part.weights, part.biases):
            fan_in, fan_out = weight.shape[1:]
            limit = math.sqrt(6.0 / (fan_in + fan_out))
            assert weight.abs().max() <= limit
            assert weight.abs().max() > 0.8 * limit or weight.numel() < 10
            assert bias.eq(0).all()


def test_he_normal_initialisation_is_the_head_variant():
    net = make(get_spec("OSPL3L-A").replace(quirks={"init": "he_normal"}), 0)
    weight = net.actor_head.weights[2][0]  # 32 x 256
    std = math.sqrt(2.0 / 32)
    assert weight.std().item() == pytest.approx(std, rel=0.1)
    assert weight.abs().max() <= 2 * std / TRUNCATED_NORMAL_STD + 1e-6


def test_initialisation_depends_only_on_the_seed():
    spec = get_spec("BSHA-A")
    def lanes(seeds):
        net = ActorCritic(spec, OBSERVATION_SIZE, ACTION_COUNT, seeds=seeds)
        return net.by_lane(net.parameters)
    first = lanes([7, 8])
    assert torch.equal(first[0], lanes([7])[0])
    assert torch.equal(first[0], lanes([3, 9, 7])[2])
    assert not torch.equal(first[0], first[1])


def test_leaky_relu_slope_is_tensorflows():
    spec = get_spec("BSHA-A")
    net = make(spec, 0)
    z = torch.tensor([[-1.0, 2.0]])
    assert net.trunk.activation.forward_(z.clone()).tolist() == [[pytest.approx(-0.2), 2.0]]
    torch_default = make(spec.replace(quirks={"leaky_relu_slope": 0.01}), 0)
    assert torch_default.trunk.activation.forward_(z.clone()).tolist() == [[pytest.approx(-0.01), 2.0]]


def test_adam_is_tensorflow_1s_epsilon_hat_form():
    parameters, m_state, v_state = torch.tensor([1.0, -2.0, 3.0]), torch.zeros(3), torch.zeros(3)
    m = v = torch.zeros(3, dtype=torch.float64)
    expected = parameters.double().clone()
    for step, grad in enumerate(([0.5, -1.0, 0.0], [0.25, 2.0, 1e-4]), start=1):
        tf1_adam_step(parameters, torch.tensor(grad), m_state, v_state, step, lr=0.1, epsilon=1e-3)
        g = torch.tensor(grad, dtype=torch.float64)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        lr_t = 0.1 * math.sqrt(1 - 0.999 ** step) / (1 - 0.9 ** step)
        expected = expected - lr_t * m / (v.sqrt() + 1e-3)
        torch.testing.assert_close(parameters.double(), expected, rtol=1e-6, atol=1e-7)


def test_the_engines_adam_steps_by_the_rule_with_its_operands_made_once():
    parameters, gradients = torch.tensor([1.0, -2.0, 3.0]), torch.zeros(3)
    adam = Adam(parameters, gradients, lr=0.1)
    by_rule, m, v = parameters.clone(), torch.zeros(3), torch.zeros(3)
    for step, grad in enumerate(([0.5, -1.0, 0.0], [0.25, 2.0, 1e-4]), start=1):
        gradients.copy_(torch.tensor(grad))
        adam.step()
        tf1_adam_step(by_rule, gradients, m, v, step, lr=0.1)
        assert torch.equal(parameters, by_rule)  # a 0-d float32 operand is the Python number's value
    assert adam.steps == 2


def test_two_optimisers_keep_separate_state_on_a_shared_trunk():
    from acteach.networks import actor_optimizer, critic_optimizer

    spec = get_spec("BSHA-A")
    net = make(spec, 0)
    actor, critic = actor_optimizer(net, spec), critic_optimizer(net, spec)
    obs, _, actions, advantages, targets, *_, row_weights = batch(net)
    net.policy_loss_backward(obs, actions, advantages, row_weights)
    actor.step()
    assert actor.steps == 1 and critic.steps == 0 and critic.m.abs().sum() == 0
    assert actor.parameters.data_ptr() == net.parameters.data_ptr()
    assert critic.parameters.data_ptr() == net.parameters[net.critic_slice].data_ptr()


@pytest.mark.parametrize("tag", ["OSPL-A", "OSHA-A", "OSTWO-H-SL"])
def test_selecting_lanes_keeps_each_lanes_vector(tag):
    net = ActorCritic(get_spec(tag), OBSERVATION_SIZE, ACTION_COUNT, seeds=[1, 2, 3])
    kept = ActorCritic(get_spec(tag), OBSERVATION_SIZE, ACTION_COUNT, seeds=[0, 0])
    kept.parameters.copy_(net.select_lanes(net.parameters, [2, 0]))
    assert torch.equal(kept.by_lane(kept.parameters), net.by_lane(net.parameters)[[2, 0]])


def reference_forward(spec, flat, lanes, obs):
    """Logits and values of every lane in float64 numpy, read from the flat parameter vector by its documented layout
    alone (the layers of rules.layout, which tests/test_rules.py pins): [actor head | trunk | critic head], each part's
    layers in order, each layer a (lanes, fan_in, fan_out) kernel block then a (lanes, 1, fan_out) bias block."""
    trunk, actor, critic, activate_trunk = layout(spec)
    trunk, actor = trunk or (), actor or ()
    values = flat.astype(np.float64)
    offset = 0

    def read(sizes):
        nonlocal offset
        layers = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            kernel = values[offset:offset + lanes * fan_in * fan_out].reshape(lanes, fan_in, fan_out)
            offset += kernel.size
            bias = values[offset:offset + lanes * fan_out].reshape(lanes, 1, fan_out)
            offset += bias.size
            layers.append((kernel, bias))
        return layers

    actor_layers, trunk_layers, critic_layers = read(actor), read(trunk), read(critic)
    assert offset == len(values)
    slope = spec.quirks.leaky_relu_slope
    activation = {"relu": lambda x: np.maximum(x, 0.0), "tanh": np.tanh,
                  "leaky_relu": lambda x: np.where(x > 0, x, slope * x)}[spec.activation]

    def forward(layers, x, activate_last):
        for index, (kernel, bias) in enumerate(layers):
            x = x @ kernel + bias
            if index < len(layers) - 1 or activate_last:
                x = activation(x)
        return x

    x = obs.astype(np.float64)
    features = forward(trunk_layers, x, activate_trunk) if trunk_layers else x
    logits = forward(actor_layers, features, False) if actor_layers else features
    return logits, forward(critic_layers, features, False)[..., 0]


FORWARD_CASES = {f"{name}, {activation}": LAYOUTS[name].replace(activation=activation)
                 for name in ("split", "shared (2019: value head on logits)", "shared (value head on hidden layer)",
                                "shared_lower")
                 for activation in ("relu", "tanh", "leaky_relu")}
FORWARD_CASES["shared, leaky relu with PyTorch's slope"] = get_spec("BSHA-A").replace(quirks={"leaky_relu_slope": 0.01})


@pytest.mark.parametrize("case", FORWARD_CASES)
def test_forward_pass_matches_an_independent_float64_computation(case):
    spec = FORWARD_CASES[case]
    net = make(spec, 6)
    generator = torch.Generator().manual_seed(6)
    net.parameters.add_(0.1 * torch.randn(net.parameters.shape, generator=generator))  # biases too are non-zero
    obs = torch.randn(LANES, 9, OBSERVATION_SIZE, generator=generator) * 2
    logits, values = reference_forward(spec, net.parameters.numpy(), LANES, obs.numpy())
    np.testing.assert_allclose(net.logits(obs).numpy(), logits, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(net.values(obs).numpy(), values, rtol=1e-5, atol=1e-5)
    assert np.abs(values).max() > 1e-2 and np.abs(logits).max() > 1e-2

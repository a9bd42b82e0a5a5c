import numpy as np
import pytest
import torch

from acteach.collection import Player, collect_batches
from acteach.lanes import make_agent
from acteach.experiments import get_spec
from acteach.variance import ESTIMATORS, gradient_variance, per_episode_gradients


@pytest.fixture(scope="module")
def report():
    return gradient_variance(steps=4000, critic_steps=200)


def test_critic_based_weights_lower_the_variance(report):
    assert report.ratio("reward_to_go") == 1.0
    assert report.ratio("critic_baseline") < 0.8
    assert report.ratio("one_step_advantage") < report.ratio("critic_baseline")
    assert report.episodes > 100 and 10 < report.mean_length < 40
    assert report.text().splitlines()[1].split() == ["weight", "Psi_t", "variance", "ratio"]


def test_the_measurement_is_reproducible(report):
    assert gradient_variance(steps=4000, critic_steps=200).variance == report.variance


def test_per_episode_gradient_matches_autograd():
    spec = get_spec("BMCSP-A").replace(batch_size=60, quirks={"cut_last_episode": False})
    net, _, _ = make_agent(spec, [3, 3])
    _, lanes = collect_batches(net, Player(spec, 2, 4), spec, [3, 3], [0, 500])
    episodes = lanes[0][:3]
    gradients = per_episode_gradients(net, spec, episodes, "reward_to_go")
    layers = [(weight[0].clone().requires_grad_(), bias[0, 0].clone().requires_grad_())
              for weight, bias in zip(net.actor_head.weights, net.actor_head.biases)]
    for row, episode in zip(gradients, episodes):
        x = torch.from_numpy(episode.obs[:-1])
        for index, (weight, bias) in enumerate(layers):
            x = x @ weight + bias
            if index < len(layers) - 1:
                x = torch.relu(x)
        chosen = torch.log_softmax(x, 1)[torch.arange(len(episode)), torch.from_numpy(episode.actions)]
        returns = torch.tensor(np.cumsum(episode.rewards[::-1])[::-1].copy())
        expected = torch.autograd.grad((chosen * returns).sum(), [p for layer in layers for p in layer])
        torch.testing.assert_close(row, torch.cat([g.reshape(-1) for g in expected]), rtol=1e-4, atol=1e-5)


def test_unknown_estimator_and_shared_network_are_rejected():
    spec = get_spec("BMCSP-A")
    with pytest.raises(ValueError, match="estimator must be one of"):
        per_episode_gradients(None, spec, [], "nope")
    with pytest.raises(ValueError, match="needs a split network"):
        per_episode_gradients(None, get_spec("BSHA-A"), [], ESTIMATORS[0])

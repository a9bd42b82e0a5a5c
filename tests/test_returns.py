import math

import pytest
import torch

from acteach.returns import (advantage, advantage_elementwise, bootstrap_targets, bootstrap_targets_elementwise,
                             monte_carlo_targets, monte_carlo_targets_elementwise, reward_to_go,
                             reward_to_go_elementwise)


def test_reward_to_go_by_hand():
    assert reward_to_go_elementwise([1.0, 2.0, 3.0], 0.5) == [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3.0]
    assert reward_to_go_elementwise([1.0, 1.0, 1.0, 1.0]) == [4.0, 3.0, 2.0, 1.0]
    assert reward_to_go_elementwise([]) == []


def test_reward_to_go_graph_by_hand():
    got = reward_to_go(torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64), 0.5)
    assert got.tolist() == [2.75, 3.5, 3.0]
    assert got.dtype == torch.float64


def test_undiscounted_cartpole_return_is_steps_left():
    # On CartPole every step pays 1, so the plain reward-to-go is T - t.
    assert reward_to_go(torch.ones(200)).tolist() == [float(200 - t) for t in range(200)]


@pytest.mark.parametrize("shape", [(), (2, 5), (5, 5)])
def test_reward_to_go_takes_one_episode(shape):
    with pytest.raises(ValueError, match="1-D tensor"):
        reward_to_go(torch.ones(shape))


@pytest.mark.parametrize("gamma", [1.0, 0.99, 0.9999, 0.95, 0.5])
@pytest.mark.parametrize("length", [1, 2, 17, 200, 300, 1000])
def test_reward_to_go_forms_agree(gamma, length):
    rewards = torch.rand(length, generator=torch.Generator().manual_seed(length), dtype=torch.float64)
    graph = reward_to_go(rewards, gamma)
    loop = torch.tensor(reward_to_go_elementwise(rewards.tolist(), gamma), dtype=torch.float64)
    torch.testing.assert_close(graph, loop, rtol=1e-12, atol=1e-12)


def test_reward_to_go_float32_matches_loop():
    rewards = torch.ones(200)
    graph = reward_to_go(rewards, 0.99)
    assert graph.dtype == torch.float32
    loop = torch.tensor(reward_to_go_elementwise([1.0] * 200, 0.99), dtype=torch.float32)
    assert torch.equal(graph, loop)
    assert math.isclose(graph[0].item(), (1 - 0.99 ** 200) / (1 - 0.99), rel_tol=1e-6)


def test_monte_carlo_targets_discounted_and_not():
    rewards = [1.0, 1.0, 1.0]
    assert monte_carlo_targets_elementwise(rewards, 0.9, discounted=True) == pytest.approx([2.71, 1.9, 1.0])
    assert monte_carlo_targets_elementwise(rewards, 0.9, discounted=False) == [3.0, 2.0, 1.0]
    assert monte_carlo_targets(torch.tensor(rewards), 0.9, discounted=False).tolist() == [3.0, 2.0, 1.0]
    torch.testing.assert_close(monte_carlo_targets(torch.tensor(rewards), 0.9, discounted=True),
                               torch.tensor([2.71, 1.9, 1.0]))


def test_bootstrap_targets_by_hand():
    rewards, next_values, bootstraps = [1.0, 1.0, 1.0], [10.0, 20.0, 30.0], [True, True, False]
    assert bootstrap_targets_elementwise(rewards, next_values, bootstraps, 0.5) == [6.0, 11.0, 1.0]
    graph = bootstrap_targets(torch.tensor(rewards), torch.tensor(next_values), torch.tensor([1.0, 1.0, 0.0]), 0.5)
    assert graph.tolist() == [6.0, 11.0, 1.0]


def test_bootstrap_forms_agree_on_random_data():
    generator = torch.Generator().manual_seed(3)
    rewards, next_values = torch.rand(50, generator=generator), torch.randn(50, generator=generator)
    bootstraps = (torch.rand(50, generator=generator) > 0.2).float()
    loop = bootstrap_targets_elementwise(rewards.tolist(), next_values.tolist(), bootstraps.bool().tolist(), 0.99)
    torch.testing.assert_close(bootstrap_targets(rewards, next_values, bootstraps, 0.99), torch.tensor(loop))


def test_advantage_by_hand():
    assert advantage_elementwise([6.0, 11.0, 1.0], [5.0, 12.0, 0.5]) == [1.0, -1.0, 0.5]
    assert advantage(torch.tensor([6.0, 11.0, 1.0]), torch.tensor([5.0, 12.0, 0.5])).tolist() == [1.0, -1.0, 0.5]
    with pytest.raises(ValueError):
        advantage_elementwise([1.0], [1.0, 2.0])

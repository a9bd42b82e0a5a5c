import copy
import math

import numpy as np
import pytest
import torch

from acteach import algorithms
from acteach.algorithms import (Episode, Transitions, collect_batch, make_agent, online_chunk, train_batch,
                                train_online, update)
from acteach.envs import make_env
from acteach.returns import reward_to_go_elementwise
from acteach.specs import get_spec


def small(tag, **changes):
    return get_spec(tag).replace(**changes)


def hand_forward(net, obs):
    """Logits and values of a split network, in float64, straight from its weight matrices."""
    def mlp(part, x):
        for index, (weight, bias) in enumerate(zip(part.weights, part.biases)):
            x = x @ weight.double() + bias.double()
            if index < len(part.weights) - 1:
                x = x.clamp(min=0)
        return x
    x = obs.double()
    return mlp(net.actor_head, x), mlp(net.critic_head, x)[:, 0]


def test_one_update_matches_a_hand_computation_of_both_losses():
    spec = small("BBSPL-A", hidden=(3,), gamma=0.9, critic_steps=2)
    env = make_env(spec.env_id)
    net, actor_opt, critic_opt = make_agent(spec, 0, env)
    obs = torch.tensor([[0.1, -0.2, 0.03, 0.4], [0.2, 0.1, -0.05, -0.3], [-0.3, 0.5, 0.1, 0.2]])
    next_obs = torch.tensor([[0.2, 0.1, -0.05, -0.3], [-0.3, 0.5, 0.1, 0.2], [0.0, 0.0, 0.0, 0.0]])
    data = Transitions(obs=obs, actions=torch.tensor([1, 0, 1]), rewards=torch.ones(3), next_obs=next_obs,
                       bootstraps=torch.tensor([1.0, 1.0, 0.0]))
    logits, values = hand_forward(net, obs)
    _, next_values = hand_forward(net, next_obs)
    targets = 1.0 + 0.9 * torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64) * next_values
    advantages = targets - values
    log_pi = torch.log_softmax(logits, 1)[torch.arange(3), data.actions]
    expected_actor = -(log_pi * advantages).mean().item()
    expected_critic = ((targets - values) ** 2).mean().item()

    before = net.parameters.clone()
    actor_loss, critic_loss = update(net, actor_opt, critic_opt, data, spec)
    assert actor_loss == pytest.approx(expected_actor, rel=1e-5, abs=1e-7)
    assert critic_loss == pytest.approx(expected_critic, rel=1e-5)
    # one actor step and two critic steps, each moving every parameter it reaches by about its learning rate
    assert actor_opt.steps == 1 and critic_opt.steps == 2
    moved = (net.parameters - before).abs()
    actor_moved = moved[net.actor_slice]
    assert actor_moved.max() == pytest.approx(spec.actor_lr, rel=1e-3)


def test_update_order_critic_first_uses_the_fitted_critic():
    spec = small("OSTWO-H", hidden=(8,))
    env = make_env(spec.env_id)
    net, actor_opt, critic_opt = make_agent(spec, 1, env)
    episode = Episode(0, 1, env)
    for _ in range(5):
        episode.step(env, [0.5, 0.5])
    data = online_chunk(episode, 0, spec)
    twin = copy.deepcopy((net, actor_opt, critic_opt))
    update(net, actor_opt, critic_opt, data, spec)

    by_hand, by_hand_actor, by_hand_critic = twin
    by_hand.td_loss_backward(data.obs, data.next_obs, data.rewards, data.bootstraps, spec.gamma, residual=True)
    by_hand_critic.step()
    with torch.no_grad():
        values = by_hand.values(torch.cat((data.obs, data.next_obs)))
    advantages = data.rewards + spec.gamma * data.bootstraps * values[5:] - values[:5]
    by_hand.policy_loss_backward(data.obs, data.actions, advantages)
    by_hand_actor.step()
    assert torch.equal(net.parameters, by_hand.parameters)


def test_refreshed_targets_differ_from_fixed_targets():
    results = {}
    for refresh in (False, True):
        spec = small("BBSPL-A", batch_size=64, critic_steps=5, quirks={"refresh_targets": refresh})
        envs = [make_env(spec.env_id) for _ in range(4)]
        net, actor_opt, critic_opt = make_agent(spec, 0, envs[0])
        batch, _ = collect_batch(net, envs, spec, 0, 0)
        update(net, actor_opt, critic_opt, batch, spec)
        results[refresh] = net.parameters[net.critic_slice].clone()
    assert not torch.equal(results[False], results[True])


def test_normalised_advantage_changes_the_actor_step_only():
    results = {}
    for normalise in (False, True):
        spec = small("BBSPL-A", batch_size=64, quirks={"normalize_advantage": normalise})
        envs = [make_env(spec.env_id) for _ in range(4)]
        net, actor_opt, critic_opt = make_agent(spec, 0, envs[0])
        batch, _ = collect_batch(net, envs, spec, 0, 0)
        update(net, actor_opt, critic_opt, batch, spec)
        results[normalise] = net.parameters.clone()
    actor, critic = net.actor_slice, net.critic_slice  # disjoint: a split network
    assert not torch.equal(results[False][actor], results[True][actor])
    assert torch.equal(results[False][critic], results[True][critic])


@pytest.mark.parametrize("tag", ["BMCSP-A", "BBSPL-A"])
def test_batch_holds_exactly_batch_size_transitions_from_whole_episodes(tag):
    spec = small(tag, batch_size=300)
    envs = [make_env(spec.env_id) for _ in range(algorithms.PARALLEL_EPISODES)]
    net, _, _ = make_agent(spec, 0, envs[0])
    batch, episodes = collect_batch(net, envs, spec, 5, 0)
    lengths = [len(episode) for episode in episodes]
    assert batch.obs.shape == (300, 4) and batch.rewards.shape == (300,)
    assert sum(lengths[:-1]) < 300 <= sum(lengths)
    assert all(episode.terminated or episode.truncated for episode in episodes)
    assert [episode.number for episode in episodes] == list(range(len(episodes)))
    cut = 300 - sum(lengths[:-1])
    # the cut episode's last kept transition is not terminal: it bootstraps from the state that followed it
    assert batch.bootstraps[-1] == (1.0 if cut < lengths[-1] else 0.0)
    if spec.target == "monte_carlo":
        full = reward_to_go_elementwise(episodes[-1].rewards, spec.gamma)
        assert batch.returns[-cut:].tolist() == pytest.approx(full[:cut], rel=1e-6)
        assert batch.returns[-1].item() == pytest.approx(full[cut - 1])


def test_batch_without_cut_keeps_every_transition():
    spec = small("BMCSP-A", batch_size=300, quirks={"cut_last_episode": False})
    envs = [make_env(spec.env_id) for _ in range(4)]
    net, _, _ = make_agent(spec, 0, envs[0])
    batch, episodes = collect_batch(net, envs, spec, 5, 0)
    assert batch.obs.shape[0] == sum(map(len, episodes)) >= 300


def test_side_by_side_collection_plays_the_same_episodes_as_one_at_a_time():
    spec = small("BMCSP-A", batch_size=500)
    played = {}
    for width in (1, 3, 16):
        envs = [make_env(spec.env_id) for _ in range(width)]
        net, _, _ = make_agent(spec, 2, envs[0])
        batch, episodes = collect_batch(net, envs, spec, 2, 10)
        played[width] = ([episode.actions for episode in episodes], batch.obs)
    assert played[1][0] == played[3][0] == played[16][0]
    assert [episode[0] for episode in played[1][0]]  # non-empty episodes
    torch.testing.assert_close(played[1][1], played[16][1], rtol=0, atol=0)


def finished_episode(terminated, truncated, length=6):
    episode = object.__new__(Episode)
    episode.observations = [np.full(4, step, dtype=np.float32) for step in range(length)]
    episode.obs = np.full(4, length, dtype=np.float32)
    episode.actions = [0] * length
    episode.rewards = [1.0] * length
    episode.terminated, episode.truncated = terminated, truncated
    return episode


@pytest.mark.parametrize("terminal, terminated, truncated, bootstraps_at_end", [
    ("done", True, False, 0.0), ("done", False, True, 0.0),
    ("terminated", True, False, 0.0), ("terminated", False, True, 1.0),
    ("never", True, False, 1.0), ("never", False, True, 1.0),
])
def test_terminal_rules(terminal, terminated, truncated, bootstraps_at_end):
    spec = small("BBSPL-A", quirks={"terminal": terminal})
    data = finished_episode(terminated, truncated).transitions(spec)
    assert data.bootstraps.tolist() == [1.0] * 5 + [bootstraps_at_end]
    assert data.next_obs[-1].tolist() == [6.0] * 4 and data.obs[0].tolist() == [0.0] * 4


@pytest.mark.parametrize("zero, expected", [(True, 0.0), (False, 1.0)])
def test_online_chunk_end_bootstrap(zero, expected):
    spec = small("OSPL-A", quirks={"zero_bootstrap_at_chunk_end": zero})
    episode = finished_episode(False, False, length=12)  # still running: the chunk ends mid-episode
    chunk = online_chunk(episode, 4, spec)
    assert chunk.obs.shape[0] == 8
    assert chunk.bootstraps.tolist() == [1.0] * 7 + [expected]


def test_two_input_chunks_keep_their_next_state():
    spec = small("OSTWO-H")
    chunk = online_chunk(finished_episode(True, False, length=5), 0, spec)
    assert chunk.bootstraps.tolist() == [1.0] * 5  # the 2019 two-input agent never masks a terminal


def test_online_epochs_are_stages_of_episodes():
    spec = small("OSPL-A", max_epoch=3, stage_size=4)
    result = train_online(spec, 0)
    assert result.epochs == 3 and len(result.episode_returns) == 12
    assert result.env_steps[-1] == sum(result.episode_returns)  # CartPole pays 1 per step
    assert result.average_return == pytest.approx(
        [np.mean(result.episode_returns[i:i + 4]) for i in (0, 4, 8)])


def test_batch_epoch_metrics_count_the_cut_tail():
    spec = small("BMCSP-A", max_epoch=2, batch_size=250)
    result = train_batch(spec, 0)
    assert result.env_steps[-1] == sum(result.episode_returns) >= 500
    assert result.epochs == 2 and all(math.isfinite(value) for value in result.actor_loss + result.critic_loss)


def test_a_run_that_diverges_is_marked_with_its_epoch():
    spec = small("BBSPL-A", max_epoch=6, batch_size=200, critic_lr=1e30, actor_lr=1e30)
    result = train_batch(spec, 0)
    assert result.diverged_at is not None and result.diverged_at < 6
    assert result.epochs == result.diverged_at
    assert not result.solved()

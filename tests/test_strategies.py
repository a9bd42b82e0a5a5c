from types import SimpleNamespace

import torch

from acteach.collection import Player
from acteach.lanes import make_agent
from acteach.returns import bootstrap_targets
from acteach.experiments import get_spec
from acteach.strategies import (advantage_from_stored_values, advantage_from_targets, advantage_from_trajectory_states,
                                advantage_from_trajectory_targets, advantage_from_trajectory_values,
                                advantage_from_transitions)

GAMMA = 0.99


def played_trajectory(seed=4):
    """One real CartPole-v0 episode under a freshly initialised policy, and that agent's critic."""
    spec = get_spec("BBSPL-A")
    net, _, _ = make_agent(spec, [seed, seed + 1])
    player = Player(spec, lanes=2, slots=1)
    player.start(0, seed, 0)
    while not player.step(net, [0]):
        pass
    rows = player.episode(0).rows(spec)
    data = SimpleNamespace(**{name: torch.from_numpy(column) for name, column in rows.items()})
    return data, lambda states: net.values(torch.stack((states, states)))[0]


def test_trajectory_really_ended():
    data, _ = played_trajectory()
    assert data.bootstrap_mask[:-1].eq(1).all() and data.bootstrap_mask[-1] == 0
    assert len(data.rewards) >= 8


def test_six_strategies_agree():
    data, critic = played_trajectory()
    states = torch.cat((data.obs, data.next_obs[-1:]))
    bootstraps = data.bootstrap_mask
    with torch.no_grad():
        values = critic(states)
    q_values = bootstrap_targets(data.rewards, values[1:], bootstraps, GAMMA)
    transitions = [(r.item(), s, s_next, bool(b)) for r, s, s_next, b
                   in zip(data.rewards, data.obs, data.next_obs, bootstraps)]
    stored = [(r.item(), v.item(), (v_next * b).item()) for r, v, v_next, b
              in zip(data.rewards, values[:-1], values[1:], bootstraps)]

    results = {
        1: torch.tensor(advantage_from_transitions(transitions, critic, GAMMA)),
        2: torch.tensor(advantage_from_stored_values(stored, GAMMA)),
        3: torch.tensor(advantage_from_targets(list(zip(q_values.tolist(), data.obs)), critic)),
        4: advantage_from_trajectory_states(data.rewards, states, bootstraps, critic, GAMMA),
        5: advantage_from_trajectory_values(data.rewards, values, bootstraps, GAMMA),
        6: advantage_from_trajectory_targets(q_values, data.obs, critic),
    }
    reference = results[4]
    assert reference.abs().max() > 0
    for number, result in results.items():
        assert result.shape == reference.shape, number
        torch.testing.assert_close(result, reference, rtol=1e-5, atol=1e-5, msg=f"strategy {number}")


def test_terminal_step_ignores_next_state():
    data, critic = played_trajectory()
    states = torch.cat((data.obs, data.next_obs[-1:]))
    moved = states.clone()
    moved[-1] += 100.0  # the state after the pole fell must not matter
    first = advantage_from_trajectory_states(data.rewards, states, data.bootstrap_mask, critic, GAMMA)
    second = advantage_from_trajectory_states(data.rewards, moved, data.bootstrap_mask, critic, GAMMA)
    assert torch.equal(first, second)

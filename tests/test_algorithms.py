import copy
import dataclasses
import math

import numpy as np
import pytest
import torch

from acteach import algorithms, collection, lanes
from acteach.algorithms import lane_groups, train, train_batch, train_online, update
from acteach.collection import Episode, Player, collect_batches, parallel_episodes, stack_block
from acteach.envs import OBSERVATION_SIZE
from acteach.lanes import keep_lanes, make_agent
from acteach.returns import reward_to_go_elementwise
from acteach.experiments import SPECS, get_spec
from acteach.specs import CORRECTED


def small(tag, **changes):
    return get_spec(tag).replace(**changes)


def hand_forward(net, lane, obs):
    """Logits and values of a split network, in float64, straight from one lane's weight matrices."""
    def mlp(part, x):
        for index, (weight, bias) in enumerate(zip(part.weights, part.biases)):
            x = x @ weight[lane].double() + bias[lane].double()
            if index < len(part.weights) - 1:
                x = x.clamp(min=0)
        return x
    x = obs.double()
    return mlp(net.actor_head, x), mlp(net.critic_head, x)[:, 0]


def block_of(rows_per_lane, width=None):
    width = width or max(len(rows["rewards"]) for rows in rows_per_lane)
    return stack_block(rows_per_lane, width)


def hand_rows():
    obs = np.array([[0.1, -0.2, 0.03, 0.4], [0.2, 0.1, -0.05, -0.3], [-0.3, 0.5, 0.1, 0.2]], dtype=np.float32)
    next_obs = np.array([[0.2, 0.1, -0.05, -0.3], [-0.3, 0.5, 0.1, 0.2], [0.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    return {"obs": obs, "next_obs": next_obs, "actions": np.array([1, 0, 1]), "rewards": np.ones(3, np.float32),
            "bootstrap_mask": np.array([1.0, 1.0, 0.0], np.float32)}


def test_one_update_matches_a_hand_computation_of_both_losses():
    spec = small("BBSPL-A", hidden=(3,), gamma=0.9, critic_steps=2)
    net, actor_opt, critic_opt = make_agent(spec, [0, 1])
    rows = hand_rows()
    shorter = {name: column[:2] for name, column in rows.items()}  # lane 1: two rows and one of padding
    data = block_of([rows, shorter])
    expected = []
    for lane, lane_rows in enumerate((rows, shorter)):
        obs = torch.from_numpy(lane_rows["obs"])
        logits, values = hand_forward(net, lane, obs)
        _, next_values = hand_forward(net, lane, torch.from_numpy(lane_rows["next_obs"]))
        targets = 1.0 + 0.9 * torch.from_numpy(lane_rows["bootstrap_mask"]).double() * next_values
        advantages = targets - values
        log_pi = torch.log_softmax(logits, 1)[torch.arange(len(obs)), torch.from_numpy(lane_rows["actions"])]
        expected.append((-(log_pi * advantages).mean().item(), ((targets - values) ** 2).mean().item()))

    before = net.parameters.clone()
    actor_losses, critic_losses = update(net, actor_opt, critic_opt, data, spec)
    for lane in range(2):
        assert actor_losses[lane] == pytest.approx(expected[lane][0], rel=1e-5, abs=1e-7)
        assert critic_losses[lane] == pytest.approx(expected[lane][1], rel=1e-5)
    # one actor step, two critic steps; Adam's first step moves each parameter it reaches by about its lr
    assert actor_opt.steps == 1 and critic_opt.steps == 2
    actor_moved = (net.parameters - before)[net.actor_slice].abs()
    assert actor_moved.max().item() == pytest.approx(spec.actor_lr, rel=1e-3)


def played(spec, seed=1, steps=5, lanes=2):
    net, actor_opt, critic_opt = make_agent(spec, [seed + lane for lane in range(lanes)])
    player = Player(spec, lanes, 1)
    for lane in range(lanes):
        player.start(lane, seed + lane, 0)
    for _ in range(steps):
        player.step(net, list(range(lanes)))
    return net, actor_opt, critic_opt, player


@pytest.mark.parametrize("slots", [1, 4])
def test_stepping_slots_one_by_one_or_together_plays_the_same_episodes(monkeypatch, slots):
    spec = small("BBSPL-A")
    net, _, _ = make_agent(spec, [3, 4])
    played = {}
    for few_slots in (0, 2 * slots):
        monkeypatch.setattr(collection, "FEW_SLOTS", few_slots)
        player = Player(spec, 2, slots)
        episodes = []
        for number in range(2 * slots):
            player.start(number, 3 + number // slots, number)
        moving = list(range(2 * slots))
        while moving:
            ended = player.step(net, moving)
            episodes.extend(player.episode(slot) for slot in ended)
            moving = [slot for slot in moving if slot not in ended]
        played[few_slots] = sorted(episodes, key=lambda episode: episode.number)
    assert len(played[0]) == 2 * slots
    for together, one_by_one in zip(*played.values()):
        assert together.number == one_by_one.number and together.terminated == one_by_one.terminated
        for name in ("obs", "actions", "rewards"):
            assert np.array_equal(getattr(together, name), getattr(one_by_one, name))


def test_keeping_some_lanes_keeps_every_slot_of_each_and_the_episodes_go_on_as_before():
    spec, slots = small("BBSPL-A"), 3
    net, _, _ = make_agent(spec, [5, 6, 7])
    whole, cut = Player(spec, 3, slots), Player(spec, 3, slots)
    for player in (whole, cut):
        for slot in range(3 * slots):
            player.start(slot, 5 + slot // slots, slot)
        player.step(net, list(range(3 * slots)))
    kept_net, _, _ = keep_lanes(spec, net, *make_agent(spec, [5, 6, 7])[1:], [2, 0], [7, 5])
    cut.keep_lanes([2, 0])
    assert cut.lanes == 2 and cut.obs.shape[0] == 2 * slots
    order = [2 * slots + slot for slot in range(slots)] + list(range(slots))
    for _ in range(4):  # each kept slot steps on from where it was, as the same slot of the whole player does
        whole.step(net, list(range(3 * slots)))
        cut.step(kept_net, list(range(2 * slots)))
    for kept_slot, slot in enumerate(order):
        mine, theirs = cut.episode(kept_slot), whole.episode(slot)
        assert mine.number == theirs.number and np.array_equal(mine.actions, theirs.actions)
        assert np.array_equal(mine.obs, theirs.obs)


def test_an_episode_is_a_copy():
    _, _, _, player = played(small("OSPL-A"), steps=3)
    episode = player.episode(0)
    assert len(episode) == 3 and episode.obs.shape == (len(episode) + 1, OBSERVATION_SIZE)
    for name in ("obs", "actions", "rewards"):
        assert not np.shares_memory(getattr(episode, name), getattr(player, name))


def chunks_from_the_start(player, spec, running=None):
    running = np.ones(player.lanes, dtype=bool) if running is None else running
    return player.chunks(np.zeros(player.lanes, dtype=np.int64), running, spec)


@pytest.mark.parametrize("tag, zero_at_chunk_end", [("OSPL-A", True), ("OSPL-A", False), ("OSTWO-H", False)])
def test_chunks_are_the_rows_of_each_lanes_episode(tag, zero_at_chunk_end):
    spec = small(tag, batch_size=30, quirks={"zero_bootstrap_at_chunk_end": zero_at_chunk_end})
    net, _, _ = make_agent(spec, [1, 2, 3])
    player = Player(spec, 3, 1)
    moving = [0, 1, 2]
    for lane in moving:
        player.start(lane, 1 + lane, 0)
    for _ in range(30):  # some episodes end within the chunk, the others are cut by it
        ended = player.step(net, moving)
        moving = [lane for lane in moving if lane not in ended]
    assert player.terminated[0] and not player.terminated[2]  # lane 0's episode ends in the chunk, lane 2's is cut
    running = np.array([True, False, True])
    block = chunks_from_the_start(player, spec, running)
    assert block.obs.shape == (3, 30, OBSERVATION_SIZE) and block.returns is None
    for lane in range(3):
        rows = player.episode(lane).rows(spec) if running[lane] else {"rewards": []}
        count = len(rows["rewards"])
        if count and spec.target == "bootstrap" and zero_at_chunk_end:
            rows["bootstrap_mask"][-1] = 0.0
        assert block.row_weights[lane].tolist() == [np.float32(1 / max(count, 1))] * count + [0.0] * (30 - count)
        for name in ("obs", "next_obs", "actions", "rewards", "bootstrap_mask"):
            column = getattr(block, name)[lane]
            assert column[count:].eq(0).all()
            if count:
                assert np.array_equal(column[:count].numpy(), rows[name])


@pytest.mark.parametrize("tag", ["OSHA-A", "OSTWO-H"])
def test_an_agent_cut_down_to_some_lanes_learns_exactly_as_those_lanes_did(tag):
    spec = small(tag, hidden=(8, 16))
    seeds = [1, 2, 3]
    net, actor_opt, critic_opt, player = played(spec, seed=1, steps=spec.batch_size, lanes=3)
    block = chunks_from_the_start(player, spec)
    update(net, actor_opt, critic_opt, block, spec)
    kept, kept_actor, kept_critic = keep_lanes(spec, net, actor_opt, critic_opt, [2, 0], [seeds[2], seeds[0]])
    player.keep_lanes([2, 0])
    assert player.lanes == 2 and player.obs.shape[0] == 2 and player.envs.state.shape == (2, OBSERVATION_SIZE)
    kept_block = chunks_from_the_start(player, spec)
    for _ in range(3):
        update(net, actor_opt, critic_opt, block, spec)
        update(kept, kept_actor, kept_critic, kept_block, spec)
    assert torch.equal(kept.by_lane(kept.parameters), net.by_lane(net.parameters)[[2, 0]])
    assert kept_actor.steps == actor_opt.steps and kept_critic.steps == critic_opt.steps


def test_online_training_drops_finished_lanes_without_changing_any_run(monkeypatch):
    spec = small("OSPL-A", max_epoch=2, stage_size=4)
    calls = []
    monkeypatch.setattr(lanes, "keep_lanes", lambda *args: calls.append(args[4]) or keep_lanes(*args))
    together = {run.seed: run.result_hash() for run in train_online(spec, [0, 1, 2, 3])}
    assert calls, "no lane finished before the others: the test does not exercise dropping lanes"
    for seed in (0, 3):
        assert together[seed] == train_online(spec, [seed])[0].result_hash()


def test_update_order_critic_first_uses_the_fitted_critic():
    spec = small("OSTWO-H", hidden=(8,))
    net, actor_opt, critic_opt, player = played(spec)
    data = chunks_from_the_start(player, spec)
    by_hand, by_hand_actor, by_hand_critic = copy.deepcopy((net, actor_opt, critic_opt))
    update(net, actor_opt, critic_opt, data, spec)

    by_hand.td_loss_backward(data.obs, data.next_obs, data.rewards, data.bootstrap_mask, data.row_weights,
                             spec.gamma, residual=True)
    by_hand_critic.step()
    values = by_hand.values(torch.cat((data.obs, data.next_obs), 1))
    advantages = data.rewards + spec.gamma * data.bootstrap_mask * values[:, 5:] - values[:, :5]
    by_hand.policy_loss_backward(data.obs, data.actions, advantages, data.row_weights)
    by_hand_actor.step()
    assert torch.equal(net.parameters, by_hand.parameters)


def batch_once(spec, seeds=(0, 1), slots=4):
    net, actor_opt, critic_opt = make_agent(spec, list(seeds))
    player = Player(spec, len(seeds), slots)
    batch, episodes = collect_batches(net, player, spec, list(seeds), [0] * len(seeds))
    return net, actor_opt, critic_opt, batch, episodes


def test_refreshed_targets_differ_from_fixed_targets():
    results = {}
    for refresh in (False, True):
        spec = small("BBSPL-A", batch_size=64, critic_steps=5, quirks={"refresh_targets": refresh})
        net, actor_opt, critic_opt, batch, _ = batch_once(spec)
        update(net, actor_opt, critic_opt, batch, spec)
        results[refresh] = net.parameters[net.critic_slice].clone()
    assert not torch.equal(results[False], results[True])


def test_normalised_advantage_changes_the_actor_step_only():
    results = {}
    for normalise in (False, True):
        spec = small("BBSPL-A", batch_size=64, quirks={"normalize_advantage": normalise})
        net, actor_opt, critic_opt, batch, _ = batch_once(spec)
        update(net, actor_opt, critic_opt, batch, spec)
        results[normalise] = net.parameters.clone()
    actor, critic = net.actor_slice, net.critic_slice  # disjoint: a split network
    assert not torch.equal(results[False][actor], results[True][actor])
    assert torch.equal(results[False][critic], results[True][critic])


@pytest.mark.parametrize("tag", ["BMCSP-A", "BBSPL-A"])
def test_batch_holds_exactly_batch_size_transitions_from_whole_episodes(tag):
    spec = small(tag, batch_size=300)
    _, _, _, batch, episodes = batch_once(spec, seeds=(5, 6), slots=parallel_episodes(spec.batch_size))
    assert batch.obs.shape == (2, 300, OBSERVATION_SIZE) and batch.row_weights.eq(1 / 300).all()
    for lane, lane_episodes in enumerate(episodes):
        lengths = [len(episode) for episode in lane_episodes]
        assert sum(lengths[:-1]) < 300 <= sum(lengths)
        assert all(episode.terminated or episode.truncated for episode in lane_episodes)
        assert [episode.number for episode in lane_episodes] == list(range(len(lane_episodes)))
        cut = 300 - sum(lengths[:-1])
        # the cut episode's last kept transition is not terminal: it bootstraps from the state that followed it
        assert batch.bootstrap_mask[lane, -1] == (1.0 if cut < lengths[-1] else 0.0)
        if spec.target == "monte_carlo":
            full = reward_to_go_elementwise(lane_episodes[-1].rewards.tolist(), spec.gamma)
            assert batch.returns[lane, -cut:].tolist() == pytest.approx(full[:cut], rel=1e-6)


def test_batch_without_cut_keeps_every_transition():
    spec = small("BMCSP-A", batch_size=300, quirks={"cut_last_episode": False})
    _, _, _, batch, episodes = batch_once(spec)
    for lane, lane_episodes in enumerate(episodes):
        rows = sum(map(len, lane_episodes))
        assert rows >= 300
        assert batch.row_weights[lane, :rows].eq(1 / rows).all() and batch.row_weights[lane, rows:].eq(0).all()


def test_side_by_side_collection_plays_the_same_episodes_as_one_at_a_time():
    spec = small("BMCSP-A", batch_size=500)
    seen = {}
    for slots in (1, 3, 16):
        net, _, _ = make_agent(spec, [2, 3])
        batch, episodes = collect_batches(net, Player(spec, 2, slots), spec, [2, 3], [10, 0])
        seen[slots] = ([episode.actions.tolist() for episode in episodes[0]], batch.obs)
    assert seen[1][0] == seen[3][0] == seen[16][0]
    assert torch.equal(seen[1][1], seen[16][1])


def finished_episode(terminated, truncated, length=6):
    return Episode(0, np.repeat(np.arange(length + 1, dtype=np.float32)[:, None], OBSERVATION_SIZE, 1),
                   np.zeros(length, dtype=np.int64), np.ones(length, dtype=np.float32), terminated, truncated)


@pytest.mark.parametrize("terminal, terminated, truncated, bootstraps_at_end", [
    ("done", True, False, 0.0), ("done", False, True, 0.0),
    ("terminated", True, False, 0.0), ("terminated", False, True, 1.0),
    ("never", True, False, 1.0), ("never", False, True, 1.0),
])
def test_terminal_rules(terminal, terminated, truncated, bootstraps_at_end):
    spec = small("BBSPL-A", quirks={"terminal": terminal})
    rows = finished_episode(terminated, truncated).rows(spec)
    assert rows["bootstrap_mask"].tolist() == [1.0] * 5 + [bootstraps_at_end]
    assert rows["next_obs"][-1].tolist() == [6.0] * OBSERVATION_SIZE
    assert rows["obs"][0].tolist() == [0.0] * OBSERVATION_SIZE


@pytest.mark.parametrize("zero, expected", [(True, 0.0), (False, 1.0)])
def test_online_chunk_end_bootstrap(zero, expected):
    spec = small("OSPL-A", quirks={"zero_bootstrap_at_chunk_end": zero})
    _, _, _, player = played(spec, steps=8)
    # A seed's first episode is fixed by the seed: it lasts more than 8 steps, so the chunk
    # ends mid-episode (the test's premise, not a condition to skip on).
    assert not (player.terminated[0] or player.truncated[0])
    block = chunks_from_the_start(player, spec)
    assert block.row_weights[0].gt(0).sum() == 8
    assert block.bootstrap_mask[0, :8].tolist() == [1.0] * 7 + [expected]


def test_two_input_chunks_never_mask_a_terminal():
    spec = small("OSTWO-H")
    rows = finished_episode(True, False, length=5).rows(spec)
    assert rows["bootstrap_mask"].tolist() == [1.0] * 5


def test_online_epochs_are_stages_of_episodes():
    spec = small("OSPL-A", max_epoch=3, stage_size=4)
    for result in train_online(spec, [0, 1]):
        assert result.epochs == 3 and len(result.episode_returns) == 12
        assert result.env_steps[-1] == sum(result.episode_returns)  # CartPole pays 1 per step
        assert result.average_return == pytest.approx(
            [np.mean(result.episode_returns[i:i + 4]) for i in (0, 4, 8)])


def test_batch_epoch_metrics_count_the_cut_tail():
    spec = small("BMCSP-A", max_epoch=2, batch_size=250)
    result, = train_batch(spec, [0])
    assert result.env_steps[-1] == sum(result.episode_returns) >= 500
    assert result.epochs == 2 and all(math.isfinite(value) for value in result.actor_loss + result.critic_loss)


@pytest.mark.filterwarnings("ignore:.*encountered in matmul:RuntimeWarning")  # the run diverges on purpose
def test_a_run_that_diverges_is_marked_with_its_epoch():
    spec = small("BBSPL-A", max_epoch=6, batch_size=200, critic_lr=1e30, actor_lr=1e30)
    diverged, = train_batch(spec, [0])
    assert diverged.diverged_at is not None and diverged.diverged_at < 6
    assert diverged.epochs == diverged.diverged_at and not diverged.solved()


@pytest.mark.filterwarnings("ignore:.*encountered in matmul:RuntimeWarning")  # the run diverges on purpose
def test_progress_counts_every_epoch_once():
    counted = []
    spec = small("OSPL-A", max_epoch=2, stage_size=3)
    train_online(spec, [0, 1, 2], on_epoch=counted.append)
    assert sum(counted) == 6
    counted.clear()
    train_batch(small("BBSPL-A", max_epoch=6, batch_size=200, critic_lr=1e30, actor_lr=1e30), [0, 1],
                on_epoch=counted.append)
    assert sum(counted) == 12


@pytest.mark.parametrize("tag", list(SPECS) + ["OSTWO-H-SL"])
@pytest.mark.parametrize("quirks", ["2019", "corrected"])
def test_every_experiment_trains_with_2019_and_corrected_behaviour(tag, quirks):
    spec = get_spec(tag).quick().replace(max_epoch=2)
    if quirks == "corrected":
        spec = spec.replace(quirks=dataclasses.replace(CORRECTED, refresh_targets=True, normalize_advantage=True))
    for result in train(spec, [0, 1]):
        assert result.epochs == 2 and result.diverged_at is None
        assert all(math.isfinite(value) for value in result.actor_loss + result.critic_loss)


def test_parallel_episodes_fit_the_batch():
    assert [parallel_episodes(size) for size in (5, 200, 3000, 4000)] == [1, 4, 16, 16]


def test_large_batches_train_in_groups_of_lanes_that_fit_the_cache():
    assert lane_groups(get_spec("BSHA-A"), range(30)) == [list(range(30))]
    assert lane_groups(get_spec("OSHA-A"), range(30)) == [list(range(30))]
    groups = lane_groups(get_spec("BBSPL-A"), range(30))
    assert [seed for group in groups for seed in group] == list(range(30)) and len(groups) == 6
    assert lane_groups(get_spec("BBSPL-A"), [4, 2, 9]) == [[4, 2, 9]]
    assert lane_groups(get_spec("BMCSP-A").replace(batch_size=20_000), [1, 2, 3, 4, 5]) == [[1, 2], [3, 4, 5]]


def test_a_run_is_the_same_in_any_group_of_lanes(monkeypatch):
    spec = small("BBSPL-A", max_epoch=2, batch_size=300, critic_steps=5)
    together = [run.result_hash() for run in train(spec, [0, 1, 2, 3, 4])]
    monkeypatch.setattr(algorithms, "L2_CACHE_BYTES", 2 * spec.batch_size * max(spec.hidden) * 4)
    assert lane_groups(spec, range(5)) == [[0, 1], [2, 3, 4]]
    assert [run.result_hash() for run in train(spec, [0, 1, 2, 3, 4])] == together

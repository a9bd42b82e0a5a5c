import gymnasium as gym
import numpy as np
import pytest

from acteach.envs import CartPoles, episode_streams, network_seed, sample_action, sample_actions


@pytest.mark.filterwarnings("ignore:.*The environment CartPole-v0 is out of date")
@pytest.mark.parametrize("one_by_one", [False, True], ids=["together", "one_by_one"])
@pytest.mark.parametrize("env_id", ["CartPole-v0", "CartPole-v1"])
def test_cartpoles_are_gymnasiums_cartpole_bit_for_bit(env_id, one_by_one):
    copies = 3
    envs = CartPoles(env_id, copies)
    references = [gym.make(env_id) for _ in range(copies)]
    rng = np.random.default_rng(0)
    for episode in range(6):
        seeds = [1000 * episode + index for index in range(copies)]
        observations = np.stack([envs.reset(index, seed) for index, seed in enumerate(seeds)])
        expected = np.stack([env.reset(seed=seed)[0] for env, seed in zip(references, seeds)])
        assert np.array_equal(observations, expected)
        moving = np.ones(copies, dtype=bool)
        # a policy that balances for a while, so that both terminations and time limits happen
        for _ in range(600):
            actions = np.where(rng.random(copies) < 0.9, (envs.state[:, 2] > 0).astype(int), rng.integers(0, 2, copies))
            if one_by_one:
                stepped = [envs.step_one(index, int(action)) if move else ((0.0,) * 4, 0.0, False, False)
                           for index, (action, move) in enumerate(zip(actions, moving))]
                obs = np.array([state for state, *_ in stepped], dtype=np.float32)
                rewards, terminated, truncated = (np.array(column) for column in list(zip(*stepped))[1:])
            else:
                obs, rewards, terminated, truncated = envs.step(actions, moving)
            for index in np.flatnonzero(moving):
                ref_obs, ref_reward, ref_terminated, ref_truncated, _ = references[index].step(int(actions[index]))
                assert np.array_equal(obs[index], ref_obs)
                assert (rewards[index], terminated[index], truncated[index]) == (ref_reward, ref_terminated,
                                                                                ref_truncated)
            moving &= ~(terminated | truncated)
            if not moving.any():
                break
    assert envs.max_steps == gym.spec(env_id).max_episode_steps


def test_time_limit_is_reached_by_a_good_policy():
    envs = CartPoles("CartPole-v0", 1)
    envs.reset(0, 3)
    for step in range(1, 201):
        _, _, terminated, truncated = envs.step((envs.state[:, 2] + 0.3 * envs.state[:, 3] > 0).astype(int),
                                               np.ones(1, dtype=bool))
        if terminated[0]:
            pytest.fail(f"the balancing policy fell at step {step}")
    assert truncated[0] and envs.steps[0] == 200


def test_copies_that_do_not_move_keep_their_state():
    envs = CartPoles("CartPole-v0", 2)
    envs.reset(0, 1)
    envs.reset(1, 2)
    before = envs.state.copy()
    envs.step(np.array([1, 1]), np.array([True, False]))
    assert not np.array_equal(envs.state[0], before[0]) and np.array_equal(envs.state[1], before[1])
    assert envs.steps.tolist() == [1, 0]


def test_episode_streams_are_per_episode_and_reproducible():
    first = episode_streams(0, 5, 200)
    assert first[0] == episode_streams(0, 5, 200)[0] and np.array_equal(first[1], episode_streams(0, 5, 200)[1])
    assert first[0] != episode_streams(0, 6, 200)[0] and first[0] != episode_streams(1, 5, 200)[0]
    assert np.array_equal(episode_streams(0, 5, 50)[1], first[1][:50])
    assert network_seed(0) != network_seed(1) and network_seed(0) != first[0]


def test_inverse_cdf_sampling():
    probabilities = np.array([[0.25, 0.75], [0.25, 0.75], [1.0, 0.0], [0.2, 0.3]], dtype=np.float32)
    assert sample_actions(probabilities, np.array([0.1, 0.3, 0.999, 0.6])).tolist() == [0, 1, 0, 1]
    draws = sample_actions(np.tile([[0.3, 0.7]], (20000, 1)), np.random.default_rng(1).random(20000))
    assert abs(draws.mean() - 0.7) < 0.01


def test_one_row_sampling_is_the_vectorised_sampling():
    rng = np.random.default_rng(2)
    probabilities = rng.dirichlet(np.ones(3), 500).astype(np.float32)
    probabilities[:3] = [[np.nan] * 3, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # a diverged policy, and certain ones
    uniforms = rng.random(500)
    uniforms[3:5] = probabilities[3:5, 0]  # u exactly on a cumulative probability
    expected = sample_actions(probabilities, uniforms).tolist()
    assert [sample_action(row, float(u)) for row, u in zip(probabilities.tolist(), uniforms)] == expected

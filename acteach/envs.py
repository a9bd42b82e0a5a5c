"""CartPole, many copies stepped together, and the random streams of a run.

:class:`CartPoles` advances any number of CartPole-v0 (or v1) copies with one set of numpy operations. It
reads its constants from gymnasium's ``CartPoleEnv`` and performs gymnasium's arithmetic in gymnasium's
order, so each copy produces exactly the states, rewards and flags of ``gymnasium.make("CartPole-v0")``
started from the same seed (a test checks this bit for bit); it is just not one Python call per step.

Every episode draws its start state and its action noise from a stream of its own, derived from the run's
seed and the episode's number. A run is therefore a function of (spec, seed) alone: the batch agent may
simulate several episodes side by side, and several runs may share these arrays, without changing what any
one episode sees.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.utils import seeding

NETWORK_STREAM, EPISODE_STREAM = 0, 1
OBSERVATION_SIZE, ACTION_COUNT = 4, 2


class CartPoles:
    """``count`` independent CartPoles with gymnasium's dynamics and its ``TimeLimit`` truncation."""

    def __init__(self, env_id: str, count: int) -> None:
        self.max_steps = gym.spec(env_id).max_episode_steps
        self.constants = CartPoleEnv()
        self.state = np.zeros((count, 4))
        self.steps = np.zeros(count, dtype=np.int64)

    def reset(self, index: int, seed: int) -> np.ndarray:
        """Start copy ``index`` as ``env.reset(seed=seed)`` does; return its observation."""
        rng, _ = seeding.np_random(seed)
        self.state[index] = rng.uniform(low=-0.05, high=0.05, size=(4,))
        self.steps[index] = 0
        return self.state[index].astype(np.float32)

    def observations(self) -> np.ndarray:
        return self.state.astype(np.float32)

    def step(self, actions: np.ndarray, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply ``actions`` to the copies where ``moving``; the others keep their state.

        Returns observations, rewards, terminated and truncated flags (meaningful where ``moving``).
        """
        c = self.constants
        x, x_dot, theta, theta_dot = self.state.T
        force = np.where(actions == 1, c.force_mag, -c.force_mag)
        costheta, sintheta = np.cos(theta), np.sin(theta)
        temp = (force + c.polemass_length * np.square(theta_dot) * sintheta) / c.total_mass
        thetaacc = (c.gravity * sintheta - costheta * temp) / (
            c.length * (4.0 / 3.0 - c.masspole * np.square(costheta) / c.total_mass))
        xacc = temp - c.polemass_length * thetaacc * costheta / c.total_mass
        moved = np.empty_like(self.state)
        moved[:, 0] = x + c.tau * x_dot
        moved[:, 1] = x_dot + c.tau * xacc
        moved[:, 2] = theta + c.tau * theta_dot
        moved[:, 3] = theta_dot + c.tau * thetaacc
        self.state = np.where(moving[:, None], moved, self.state)
        self.steps += moving
        # |x| > limit is x < -limit or x > limit, exactly
        terminated = (np.abs(self.state[:, 0]) > c.x_threshold) | (np.abs(self.state[:, 2]) > c.theta_threshold_radians)
        truncated = self.steps >= self.max_steps
        return self.observations(), np.ones(len(self.steps), dtype=np.float32), terminated, truncated


def network_seed(seed: int) -> int:
    """The seed of the run's weight initialisation."""
    return int(np.random.SeedSequence(seed, spawn_key=(NETWORK_STREAM,)).generate_state(1)[0])


def episode_streams(seed: int, episode: int, steps: int) -> tuple[int, np.ndarray]:
    """Episode ``episode`` of run ``seed``: the seed of its reset, and one uniform number per step for its actions."""
    sequence = np.random.SeedSequence(seed, spawn_key=(EPISODE_STREAM, episode))
    reset_seed = int(sequence.generate_state(1)[0])
    return reset_seed, np.random.Generator(np.random.PCG64(sequence)).random(steps)


def sample_actions(probabilities: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling, one action per row: the first action whose cumulative probability exceeds u."""
    cumulative = np.cumsum(probabilities.astype(np.float64), axis=1)
    return (uniforms[:, None] >= cumulative[:, :-1]).sum(axis=1)

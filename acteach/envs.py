"""CartPole, many copies stepped together, and the random streams of a run.

:class:`CartPoles` advances any number of CartPole-v0 (or v1) copies with one set
of numpy operations, or a single copy in plain Python floats. It reads its constants
from gymnasium's ``CartPoleEnv`` and performs gymnasium's arithmetic in gymnasium's order
(:func:`euler_step`, written once for both), so each copy produces exactly the states,
rewards and flags of ``gymnasium.make("CartPole-v0")`` started from the same seed (a test
checks this bit for bit); it is just not one Python call per step.

Every episode draws its start state and its action noise from a stream of its own, derived
from the run's seed and the episode's number. A run is therefore a function of
(spec, seed) alone: the batch agent may simulate several episodes side by side, and
several runs may share these arrays, without changing what any one episode sees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.utils import seeding

NETWORK_STREAM, EPISODE_STREAM = 0, 1
OBSERVATION_SIZE, ACTION_COUNT = 4, 2


class CartPoles:
    """``count`` independent CartPoles with gymnasium's dynamics and its
    ``TimeLimit`` truncation."""

    def __init__(self, env_id: str, count: int) -> None:
        self.max_steps = gym.spec(env_id).max_episode_steps
        self.constants = CartPoleEnv()
        self.state = np.zeros((count, OBSERVATION_SIZE))
        self.steps = np.zeros(count, dtype=np.int64)

    def reset(self, index: int, seed: int) -> np.ndarray:
        """Start copy ``index`` as ``env.reset(seed=seed)`` does; return its
        observation."""
        rng, _ = seeding.np_random(seed)
        self.state[index] = rng.uniform(low=-0.05, high=0.05, size=(OBSERVATION_SIZE,))
        self.steps[index] = 0
        return self.state[index].astype(np.float32)

    def keep(self, indices: Sequence[int]) -> None:
        """Keep only the copies ``indices``, renumbered in that order."""
        self.state, self.steps = self.state[indices], self.steps[indices]

    def observations(self) -> np.ndarray:
        return self.state.astype(np.float32)

    def step(self, actions: np.ndarray, moving: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply ``actions`` to the copies where ``moving``; the others keep their state.

        Returns observations, rewards, terminated and truncated flags (meaningful where
        ``moving``).
        """
        c = self.constants
        force = np.where(actions == 1, c.force_mag, -c.force_mag)
        moved = np.stack(euler_step(*self.state.T, force, c, np.cos, np.sin), axis=1)
        self.state = np.where(moving[:, None], moved, self.state)
        self.steps += moving
        terminated = has_fallen(self.state[:, 0], self.state[:, 2], c)
        truncated = self.steps >= self.max_steps
        return (self.observations(), np.ones(len(self.steps), dtype=np.float32),
                terminated, truncated)

    def step_one(self, index: int, action: int
                 ) -> tuple[tuple[float, float, float, float], float, bool, bool]:
        """:meth:`step` for copy ``index`` alone, in Python floats: for a handful
        of copies, numpy's cost per call is larger than the arithmetic. The same float64
        operations in the same order give the same bits.

        Returns the new state (float64; the observation is its float32 cast), reward,
        terminated, truncated.
        """
        c = self.constants
        state = euler_step(*self.state[index].tolist(),
                           c.force_mag if action == 1 else -c.force_mag, c,
                           math.cos, math.sin)
        self.state[index] = state
        steps = int(self.steps[index]) + 1
        self.steps[index] = steps
        return (state, 1.0, bool(has_fallen(state[0], state[2], c)),
                steps >= self.max_steps)


def euler_step(x, x_dot, theta, theta_dot, force, c: CartPoleEnv, cos, sin):
    """gymnasium's CartPole update (its default Euler integrator), operation for
    operation, on floats or on numpy arrays of many copies alike; ``cos`` and ``sin`` are
    math's or numpy's."""
    costheta, sintheta = cos(theta), sin(theta)
    temp = (force + c.polemass_length * (theta_dot * theta_dot) * sintheta) / c.total_mass
    thetaacc = (c.gravity * sintheta - costheta * temp) / (
        c.length * (4.0 / 3.0 - c.masspole * (costheta * costheta) / c.total_mass))
    xacc = temp - c.polemass_length * thetaacc * costheta / c.total_mass
    return (x + c.tau * x_dot, x_dot + c.tau * xacc, theta + c.tau * theta_dot,
            theta_dot + c.tau * thetaacc)


def has_fallen(x, theta, c: CartPoleEnv):
    """gymnasium's termination: the cart left the track or the pole tilted too far
    (|x| > limit is exactly x < -limit or x > limit)."""
    return (abs(x) > c.x_threshold) | (abs(theta) > c.theta_threshold_radians)


def network_seed(seed: int) -> int:
    """The seed of the run's weight initialisation."""
    return int(np.random.SeedSequence(seed, spawn_key=(NETWORK_STREAM,))
               .generate_state(1)[0])


def episode_streams(seed: int, episode: int, steps: int) -> tuple[int, np.ndarray]:
    """Episode ``episode`` of run ``seed``: the seed of its reset, and one uniform number
    per step for its actions."""
    sequence = np.random.SeedSequence(seed, spawn_key=(EPISODE_STREAM, episode))
    reset_seed = int(sequence.generate_state(1)[0])
    return reset_seed, np.random.Generator(np.random.PCG64(sequence)).random(steps)


def sample_actions(probabilities: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling, one action per row: the first action whose cumulative
    probability exceeds u."""
    cumulative = np.cumsum(probabilities.astype(np.float64), axis=1)
    return (uniforms[:, None] >= cumulative[:, :-1]).sum(axis=1)


def sample_action(probabilities: Sequence[float], uniform: float) -> int:
    """:func:`sample_actions` for one row in Python floats: the same float64 sums
    and comparisons, so the same action (also when a diverged policy's probabilities
    are NaN)."""
    cumulative, action = 0.0, 0
    for probability in probabilities[:-1]:
        cumulative += probability
        action += uniform >= cumulative
    return action

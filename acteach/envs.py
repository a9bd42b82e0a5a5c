"""The environment and the random streams of a run.

Every episode draws its start state and its action noise from a stream of its own, derived from the run's
seed and the episode's number. A run is therefore a function of (spec, seed) alone, and the batch agent may
simulate several episodes side by side without changing what any one of them sees.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np

NETWORK_STREAM, EPISODE_STREAM = 0, 1


def make_env(env_id: str) -> gym.Env:
    """A gymnasium environment with its registered time limit (200 steps for CartPole-v0)."""
    with warnings.catch_warnings():
        # CartPole-v0 is the essay's environment; gymnasium still ships it and warns, once per process, that
        # v1 exists. The warning says nothing about our results, and would appear only in a process's first run.
        warnings.filterwarnings("ignore", message=r".*The environment CartPole-v0 is out of date")
        return gym.make(env_id)


def network_seed(seed: int) -> int:
    """The seed of the run's weight initialisation."""
    return int(np.random.SeedSequence(seed, spawn_key=(NETWORK_STREAM,)).generate_state(1)[0])


def episode_streams(seed: int, episode: int) -> tuple[int, np.random.Generator]:
    """Episode ``episode`` of run ``seed``: the seed of its ``env.reset`` and the generator of its actions."""
    sequence = np.random.SeedSequence(seed, spawn_key=(EPISODE_STREAM, episode))
    reset_seed = int(sequence.generate_state(1)[0])
    return reset_seed, np.random.Generator(np.random.PCG64(sequence))


def sample_action(probabilities: list[float], uniform: float) -> int:
    """Inverse-CDF sampling: the first action whose cumulative probability exceeds ``uniform`` in [0, 1)."""
    cumulative = 0.0
    for action, probability in enumerate(probabilities):
        cumulative += probability
        if uniform < cumulative:
            return action
    return len(probabilities) - 1

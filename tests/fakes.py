"""Made-up runs for the tests that need results without training them."""

from acteach.record import RunResult
from acteach.results import ExperimentResults
from acteach.experiments import SPECS

SOLVED = [100.0, 150.0, 200.0, 200.0, 200.0, 200.0, 200.0]
COLLAPSED = [20.0, 9.4, 9.4, 9.4, 9.4, 9.4, 9.4]
SLOW = [20.0, 60.0, 120.0, 150.0, 170.0, 180.0, 196.0]


def fake_result(spec, seed, value=123.0):
    """A one-epoch run of ``spec`` whose parameter hash says it was never trained."""
    return RunResult(tag=spec.tag, spec_key=spec.key(), seed=seed, average_return=[value], actor_loss=[0.0],
                     critic_loss=[0.0], env_steps=[1], episode_returns=[value], diverged_at=None,
                     parameter_hash="fake")


def run_with(returns, seed=0, diverged_at=None):
    """A run whose per-epoch average returns are ``returns``."""
    return RunResult(tag="BMCSP-A", spec_key="k", seed=seed, average_return=list(returns),
                     actor_loss=[0.0] * len(returns), critic_loss=[0.0] * len(returns),
                     env_steps=list(range(1, len(returns) + 1)), episode_returns=[], diverged_at=diverged_at,
                     parameter_hash="h")


def experiment(tag, curves):
    return ExperimentResults(SPECS[tag], [run_with(curve, seed=seed) for seed, curve in enumerate(curves)])


def pair():
    """Thirty-seed-like results and five-seed-like ones of BSHA-A."""
    ours = experiment("BSHA-A", [SOLVED] * 6 + [COLLAPSED] * 3 + [SLOW])
    theirs = experiment("BSHA-A", [SOLVED] + [COLLAPSED] * 4)
    return ours, theirs

"""acteach: one-step Advantage Actor-Critic, derived, implemented and reproduced
on CartPole-v0.

Two agents: :mod:`~acteach.a2c`, the readable one (one seed, torch.nn and autograd,
one function per equation), and the engine that the experiments run on, which trains the
seeds of an experiment side by side: :mod:`~acteach.collection` (episodes and batches),
:mod:`~acteach.lanes` (seeds side by side), :mod:`~acteach.algorithms` (the update and the
two loops), :mod:`~acteach.networks` (hand-written gradients) and :mod:`~acteach.envs`.
Around them: :mod:`~acteach.specs` (the experiments), :mod:`~acteach.returns`
and :mod:`~acteach.strategies` (targets and advantages), :mod:`~acteach.record`
(one run), :mod:`~acteach.runner` (workers and the cache), :mod:`~acteach.sweeps`
and :mod:`~acteach.studies` (grids of experiments), :mod:`~acteach.results`,
:mod:`~acteach.stats` and :mod:`~acteach.evidence` (summaries, tests, equivalence and
power), :mod:`~acteach.original`, :mod:`~acteach.reproduction` and :mod:`~acteach.report`
(the 2019 runs, the comparison with them and its verdicts), :mod:`~acteach.plots` and
:mod:`~acteach.cli`.
"""

from .cpu import pin_this_process

pin_this_process()

from .record import RunResult  # noqa: E402
from .results import ExperimentResults  # noqa: E402
from .runner import run, run_many  # noqa: E402
from .experiments import ALIASES, SPECS, VARIANTS, get_spec  # noqa: E402
from .specs import ExperimentSpec, Quirks  # noqa: E402

__version__ = "0.1.0"
__all__ = ["ALIASES", "SPECS", "VARIANTS", "ExperimentResults", "ExperimentSpec",
           "Quirks", "RunResult", "get_spec", "run", "run_many"]

"""acteach: one-step Advantage Actor-Critic, derived, implemented and reproduced
on CartPole-v0.

The modules stand in layers, each importing only from its own and those below it
(``tests/test_architecture.py`` checks the import graph). *Foundations*:
:mod:`~acteach.specs` and :mod:`~acteach.experiments` (what a run is, and the essay's
experiments), :mod:`~acteach.rules` and :mod:`~acteach.returns` (what both agents compute
alike), :mod:`~acteach.envs`, :mod:`~acteach.cpu`, :mod:`~acteach.record`,
:mod:`~acteach.results`, :mod:`~acteach.stats`, :mod:`~acteach.settings`,
:mod:`~acteach.errors`. *Agents*:
:mod:`~acteach.a2c`, the readable one (one seed, torch.nn and autograd), and the engine
the experiments run on, which trains the seeds of an experiment side by side
(:mod:`~acteach.networks`, :mod:`~acteach.collection`, :mod:`~acteach.lanes`,
:mod:`~acteach.algorithms`). *Running*: :mod:`~acteach.cache`, :mod:`~acteach.store`,
:mod:`~acteach.runner`, :mod:`~acteach.schedule`, :mod:`~acteach.cluster`,
:mod:`~acteach.sweeps`, :mod:`~acteach.studies`. *Analysis*: :mod:`~acteach.original`,
:mod:`~acteach.evidence`, :mod:`~acteach.reproduction`, :mod:`~acteach.report`.
*Exhibits*: :mod:`~acteach.plots`, :mod:`~acteach.diagrams`, :mod:`~acteach.strategies`,
:mod:`~acteach.variance`, :mod:`~acteach.provenance`, :mod:`~acteach.notebook`. And the
command line, :mod:`~acteach.cli`.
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

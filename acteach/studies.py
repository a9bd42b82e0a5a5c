"""The book's two studies, as sweeps: each 2019 behaviour measured, and the essay's claims
of sensitivity.

*Details*: for each experiment and each field of :class:`~acteach.specs.Quirks` that
can change its runs, the experiment with that one field switched, against the experiment
as it ran in 2019; then all of :data:`~acteach.specs.CORRECTED` at once. *Sensitivity*:
OSPL-A and OSPL3L-A over their learning rates, discount factor, critic loop length
and chunk size, one at a time, and BSHA-A over its batch size up to large batches.

Every point runs the book's seeds. The full studies take hours on two cores,
so each also has a *CI subset*, the chapter's default, which takes about ten minutes;
``python -m acteach sweep details --full`` (or ``sensitivity``) runs the rest.
An :class:`Effect` names the runs to compare with the base experiment's own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import SpecError
from .results import ExperimentResults
from .runner import BOOK_SEEDS
from .experiments import SPECS, get_spec
from .specs import CORRECTED, ExperimentSpec, Quirks
from .sweeps import Changes, Sweep, point

QUIRK_FIELDS = tuple(field.name for field in dataclasses.fields(Quirks))

ALTERNATIVES = {"update_order": "critic_first", "refresh_targets": True,
                "normalize_advantage": True, "leaky_relu_slope": 0.01,
                "init": "he_normal"}
"""The other value each :class:`~acteach.specs.Quirks` field documents, for the fields
:data:`CORRECTED` keeps at the 2019 value: critic before actor (the two-input agent's
order), targets recomputed at each critic step, the advantage standardised, PyTorch's
default slope, He-normal kernels (the 2019 repository's later HEAD)."""

SENSITIVITY = {
    "OSPL-A": {"actor_lr": (1e-5, 3e-5, 1e-4, 3e-4, 1e-3),
               "critic_lr": (5e-5, 1.5e-4, 5e-4, 1.5e-3, 5e-3),
               "gamma": (0.9, 0.99, 0.995, 0.999, 0.9999),
               "critic_steps": (1, 2, 4, 8, 16),
               "batch_size": (2, 4, 8, 16, 32)},
    "OSPL3L-A": {"actor_lr": (5e-6, 1.5e-5, 5e-5, 1.5e-4, 5e-4),
                 "critic_lr": (5e-5, 1.5e-4, 5e-4, 1.5e-3, 5e-3),
                 "gamma": (0.9, 0.99, 0.995, 0.999, 0.9999),
                 "critic_steps": (1, 2, 4, 8, 16),
                 "batch_size": (5, 10, 20, 40, 80)},
    "BSHA-A": {"batch_size": (50, 100, 200, 500, 1000, 2000, 4000)},
}
"""The values swept, around each experiment's own (which is among them): learning rates
from a tenth to ten times it; discount factors whose horizons 1/(1-gamma) run from 10
steps to 10 000, 200 being an episode's length; critic loops of 1 to 16 steps; chunks from
a quarter to four times the essay's; BSHA-A's batches from a quarter of an episode's worth
to BMCSP-A's 4000 transitions."""

DETAILS_CI = {"OSPL-A": ("zero_bootstrap_at_chunk_end", "terminal", "CORRECTED"),
              "BSHA-A": ("value_head",), "BBSPL-A": ("refresh_targets",)}
"""The chapter's default: the two bugs of the online bootstrap agent, one at a time and
together (OSPL-A, a cheap experiment), and the two effects that short runs of two seeds
suggest: the value head on the hidden layer for BSHA-A, recomputed targets for BBSPL-A."""

SENSITIVITY_CI = {"OSPL-A": {"actor_lr": SENSITIVITY["OSPL-A"]["actor_lr"]},
                  "BSHA-A": {"batch_size": (50, 100, 200)}}
"""The chapter's default: OSPL-A over its actor learning rate, and BSHA-A over its small
batches (a batch of 500 costs about three times the essay's 200, and the cost grows
with the batch)."""


@dataclass(frozen=True)
class Effect:
    """One comparison of a study: the runs tagged ``tag`` (the ``experiment`` with
    ``changes``) against the experiment's own runs."""

    experiment: str
    name: str
    """The Quirks field or hyperparameter changed, or ``"CORRECTED"``."""
    changes: Changes
    tag: str

    def compare(self, results: dict[str, ExperimentResults]
                ) -> tuple[ExperimentResults, ExperimentResults]:
        """(experiment's runs, changed runs) out of the results of the study's sweep."""
        return results[self.experiment], results[self.tag]


@dataclass(frozen=True)
class Study:
    """A sweep and the comparisons it exists for."""

    sweep: Sweep
    effects: tuple[Effect, ...]

    def run(self, **options) -> dict[str, ExperimentResults]:
        """Train what is not cached; see :meth:`acteach.sweeps.Sweep.run`."""
        return self.sweep.run(**options)


def affects(field: str, spec: ExperimentSpec) -> bool:
    """Whether the Quirks field ``field`` can change a run of ``spec``: whether ``spec``
    reaches the code it switches (tests check that the others train the same bits whatever
    the field says)."""
    if field not in QUIRK_FIELDS:
        raise SpecError(f"unknown Quirks field {field!r}; "
                        f"fields: {', '.join(QUIRK_FIELDS)}")
    reaches = {
        "zero_bootstrap_at_chunk_end": (spec.algorithm == "online"
                                        and spec.target == "bootstrap"),
        "terminal": spec.target != "monte_carlo",
        "residual_gradient": spec.target == "two_input",
        "value_head": spec.network == "shared",
        "cut_last_episode": spec.algorithm == "batch",
        "refresh_targets": spec.target == "bootstrap" and spec.critic_steps > 1,
        "leaky_relu_slope": spec.activation == "leaky_relu",
    }
    # normalize_advantage, update_order and init change every run
    return reaches.get(field, True)


def switched(field: str, spec: ExperimentSpec) -> object:
    """The value a detail study gives ``field``: CORRECTED's, else the documented
    alternative, else (for a spec that has both already) the 2019 value; ``ValueError``
    when all three are the spec's own."""
    own = getattr(spec.quirks, field)
    for value in (getattr(CORRECTED, field), ALTERNATIVES.get(field),
                  getattr(Quirks(), field)):
        if value is not None and value != own:
            return value
    raise SpecError(f"quirks.{field} has no other value to study for {spec.tag}")


def details(experiments: dict[str, Iterable[str]] | None = None,
            seeds: Iterable[int] = BOOK_SEEDS,
            name: str = "details", quick: bool = False) -> Study:
    """Each experiment with each Quirks field that affects it switched, one at a time,
    and with ``"CORRECTED"`` all of CORRECTED's changes that affect it at once.
    ``experiments`` maps tags to those names (default: every field and CORRECTED,
    the eight experiments); ``quick`` starts from their quick versions."""
    experiments = experiments or {tag: (*QUIRK_FIELDS, "CORRECTED") for tag in SPECS}
    points, effects = [], []
    for tag, fields in experiments.items():
        spec = get_spec(tag, quick=quick)
        points.append(point(spec))
        for field in fields:
            if field != "CORRECTED" and affects(field, spec):
                switch = point(spec, [(f"quirks.{field}", switched(field, spec))])
                points.append(switch)
                effects.append(Effect(tag, field, switch.changes, switch.spec.tag))
        if "CORRECTED" in fields:
            fixes = [(f"quirks.{field}", getattr(CORRECTED, field))
                     for field in QUIRK_FIELDS
                     if affects(field, spec)
                     and getattr(CORRECTED, field) != getattr(spec.quirks, field)]
            corrected = point(spec, fixes, label="CORRECTED" if len(fixes) > 1 else "")
            points.append(corrected)
            effects.append(
                Effect(tag, "CORRECTED", corrected.changes, corrected.spec.tag))
    return Study(Sweep(name, tuple(points), tuple(seeds)), tuple(effects))


def sensitivity(grids: dict[str, dict[str, Iterable[object]]] | None = None,
                seeds: Iterable[int] = BOOK_SEEDS,
                name: str = "sensitivity", quick: bool = False) -> Study:
    """Each experiment of ``grids`` (default :data:`SENSITIVITY`) over each of its fields,
    one at a time; ``quick`` starts from the experiments' quick versions."""
    points, effects = [], []
    for tag, axes in (grids or SENSITIVITY).items():
        spec = get_spec(tag, quick=quick)
        points.append(point(spec))
        for field, values in axes.items():
            for value in values:
                if value != getattr(spec, field):
                    changed = point(spec, [(field, value)])
                    points.append(changed)
                    effects.append(Effect(tag, field, changed.changes, changed.spec.tag))
    return Study(Sweep(name, tuple(points), tuple(seeds)), tuple(effects))


def study(name: str, full: bool = False, seeds: Iterable[int] = BOOK_SEEDS,
          quick: bool = False) -> Study:
    """``"details"`` or ``"sensitivity"``: the CI subset (the chapter's default),
    or with ``full`` everything."""
    title = name if full else f"{name} (CI subset)"
    if name == "details":
        return details(None if full else DETAILS_CI, seeds, title, quick)
    if name == "sensitivity":
        return sensitivity(None if full else SENSITIVITY_CI, seeds, title, quick)
    raise SpecError(f"unknown study {name!r}; studies: {', '.join(STUDIES)}")


STUDIES = ("details", "sensitivity")

"""Sweeps: specs made from a base spec by changing some of its fields, times seeds,
run like any experiment.

A sweep is data: its points (each a base spec with some fields changed, under a tag
that says which, e.g. ``OSPL-A[actor_lr=3e-4]``) and its seeds. Every point is
built and validated when the sweep is, so an unknown field or an impossible value is
a ``ValueError`` naming it before anything trains. Fields are the spec's own (``gamma``,
``batch_size``, ...) or its quirks' (``quirks.terminal``, ...). The runs go through
:func:`acteach.runner.run_many`: the same workers, cache and Ray cluster as the
experiments themselves, and a point without changes is the base experiment itself,
under its own tag and cache.

    >>> from acteach.experiments import get_spec
    >>> sweep = grid(get_spec("OSPL-A"),
    ...              {"actor_lr": [1e-4, 3e-4], "quirks.init": ["he_normal"]})
    >>> [point.spec.tag for point in sweep.points]
    ['OSPL-A[actor_lr=1e-4,init=he_normal]', 'OSPL-A[actor_lr=3e-4,init=he_normal]']
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from .errors import SpecError
from .results import ExperimentResults
from .cache import cache_path
from .runner import BOOK_SEEDS, check_seeds, run_many
from .specs import ExperimentSpec, Quirks

NOT_SWEPT = ("tag", "title", "observation", "note", "quirks")
"""Fields a sweep does not change: prose, and the quirks as a whole (sweep
``quirks.<field>`` instead)."""

Changes = tuple[tuple[str, object], ...]


@dataclass(frozen=True)
class Point:
    """One spec of a sweep: the base experiment with ``changes`` applied, tagged
    with them."""

    base: ExperimentSpec
    changes: Changes
    spec: ExperimentSpec


def point(base: ExperimentSpec,
          changes: Mapping[str, object] | Iterable[tuple[str, object]] = (),
          label: str = "") -> Point:
    """The point of ``base`` with ``changes`` (field path -> value); ``label`` replaces
    the changes in its tag.

    Raises ``ValueError`` naming the field when a field does not exist or its value cannot
    describe a run.
    """
    changes = tuple(changes.items() if isinstance(changes, Mapping) else changes)
    fields, quirks = {}, {}
    for path, value in changes:
        section, _, name = path.rpartition(".")
        if section not in ("", "quirks"):
            raise SpecError(f"unknown field {path!r}: a sweep changes spec fields "
                            "or quirks.<field>")
        known = _quirk_fields() if section else _spec_fields()
        if name not in known:
            raise SpecError(f"unknown field {path!r}; fields: {', '.join(known)}")
        (quirks if section else fields)[name] = value
    if quirks:
        fields["quirks"] = quirks
    words = label or ",".join(f"{path.removeprefix('quirks.')}={format_value(value)}"
                              for path, value in changes)
    tag = f"{base.tag}[{words}]" if changes else base.tag
    try:
        spec = base.replace(tag=tag, **fields)
    except (TypeError, ValueError) as error:
        raise SpecError(f"sweep point {tag}: {error}") from None
    return Point(base, changes, spec)


@dataclass(frozen=True)
class Sweep:
    """Points times seeds: ``len(points) * len(seeds)`` runs. Points that would train
    the same runs are merged."""

    name: str
    points: tuple[Point, ...]
    seeds: tuple[int, ...] = BOOK_SEEDS

    def __post_init__(self) -> None:
        object.__setattr__(self, "seeds", tuple(check_seeds(self.seeds)))
        unique: dict[str, Point] = {}
        for each in self.points:
            unique.setdefault(each.spec.key(), each)
        object.__setattr__(self, "points", tuple(unique.values()))
        tags = [each.spec.tag for each in self.points]
        if len(set(tags)) != len(tags):
            repeated = next(tag for tag in tags if tags.count(tag) > 1)
            raise SpecError(f"sweep {self.name}: two different points are both "
                            f"tagged {repeated}")

    @property
    def specs(self) -> list[ExperimentSpec]:
        return [each.spec for each in self.points]

    @property
    def runs(self) -> int:
        return len(self.points) * len(self.seeds)

    def __add__(self, other: Sweep) -> Sweep:
        seeds = tuple(dict.fromkeys(self.seeds + other.seeds))
        return Sweep(f"{self.name} + {other.name}", self.points + other.points, seeds)

    def with_seeds(self, seeds: Iterable[int]) -> Sweep:
        return dataclasses.replace(self, seeds=tuple(seeds))

    def find(self, spec: ExperimentSpec) -> Point:
        """The point that trains what ``spec`` trains (``KeyError`` if there is none)."""
        for each in self.points:
            if each.spec.key() == spec.key():
                return each
        raise KeyError(f"sweep {self.name!r} has no point that trains {spec.tag}")

    def missing(self) -> int:
        """How many of the sweep's runs are not in the cache yet."""
        return sum(not cache_path(spec, seed).exists()
                   for spec in self.specs for seed in self.seeds)

    def run(self, *, use_cache: bool = True, workers: int | None = None,
            progress: bool | None = None, ray_address: str | None = None,
            echo: Callable[[str], None] | None = print) -> dict[str, ExperimentResults]:
        """Train what is not cached (:func:`~acteach.runner.run_many`); results by point
        tag. ``echo`` gets two lines: the number of runs before, the time taken after."""
        to_train = self.missing() if use_cache else self.runs
        if echo:
            echo(f"sweep {self.name}: {len(self.points)} specs x {len(self.seeds)} seeds "
                 f"= {self.runs} runs, {to_train} to train")
        start = time.perf_counter()
        results = run_many(self.specs, self.seeds, use_cache=use_cache, workers=workers,
                           progress=progress, ray_address=ray_address)
        if echo:
            seconds = time.perf_counter() - start
            echo(f"sweep {self.name}: {self.runs} runs ready, "
                 f"{to_train} trained in {seconds:.1f} s")
        return results


def grid(base: ExperimentSpec, axes: Mapping[str, Iterable[object]],
         seeds: Iterable[int] = BOOK_SEEDS, name: str = "") -> Sweep:
    """Every combination of the values of ``axes`` (field path -> values), applied
    to ``base``."""
    paths = list(axes)
    points = [point(base, zip(paths, values))
              for values in itertools.product(*(tuple(axes[p]) for p in paths))]
    return Sweep(name or f"{base.tag} over {', '.join(paths)}", tuple(points),
                 tuple(seeds))


def one_at_a_time(base: ExperimentSpec, axes: Mapping[str, Iterable[object]],
                  seeds: Iterable[int] = BOOK_SEEDS, name: str = "") -> Sweep:
    """Each field of ``axes`` over its values, the others at the base's values (a value
    equal to the base's is the base itself)."""
    points = [point(base, [(path, value)] if value != _value(base, path) else ())
              for path, values in axes.items() for value in values]
    return Sweep(name or f"{base.tag}, one of {', '.join(axes)} at a time",
                 tuple(points), tuple(seeds))


def parse_axis(text: str, base: ExperimentSpec) -> tuple[str, tuple[object, ...]]:
    """``"actor_lr=1e-4,3e-4"`` -> ``("actor_lr", (1e-4, 3e-4))``, each value read
    as the type of ``base``'s value (``hidden`` as ``32x32``, booleans as true/false)."""
    path, equals, values = text.partition("=")
    if not equals or not values:
        raise SpecError(f"an axis is FIELD=VALUE[,VALUE...], got {text!r}")
    # an unknown field is named here, before any value is read
    point(base, [(path, _value(base, path))])
    current = _value(base, path)
    return path, tuple(_read(path, word, current) for word in values.split(","))


def format_value(value: object) -> str:
    """A value as a tag shows it: ``3e-4``, ``0.999``, ``32x32``, ``True``."""
    if isinstance(value, tuple):
        return "x".join(map(str, value))
    if not isinstance(value, float):
        return str(value)
    plain = f"{value:.6g}"
    mantissa, _, exponent = f"{value:.5e}".partition("e")
    scientific = f"{float(mantissa):g}e{int(exponent)}"
    # the first if as short
    return min((scientific, plain) if abs(value) < 0.01 else (plain, scientific), key=len)


def _read(path: str, word: str, current: object) -> object:
    try:
        if isinstance(current, bool):
            return {"true": True, "false": False}[word.lower()]
        if isinstance(current, tuple):
            return tuple(int(size) for size in word.split("x"))
        return type(current)(word)
    except (KeyError, ValueError):
        kind = {bool: "true or false", tuple: "sizes like 32x32", int: "an integer",
                float: "a number"}
        raise SpecError(f"{path}: cannot read {word!r} as "
                        f"{kind.get(type(current), 'a value')}") from None


def _value(spec: ExperimentSpec, path: str) -> object:
    section, _, name = path.rpartition(".")
    return getattr(spec.quirks if section == "quirks" else spec, name, None)


def _spec_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(ExperimentSpec) if f.name not in NOT_SWEPT]


def _quirk_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(Quirks)]

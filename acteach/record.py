"""The record of one run: what training produces and the cache stores, and the measures
read off it.

A run's metrics are the four the 2019 code logged once per epoch: the average return
of the epoch's episodes, the actor loss and the critic loss, and the cumulative number
of environment steps. Each loss is measured just before the update it drives: the batch
agent makes one update per epoch, the online agent many, and its epoch logs their mean.
The measures follow CartPole-v0's definition of solved: an average return of 195.

Training imports this module, so it is part of the code whose hash keys the results cache;
summaries over many runs live in :mod:`acteach.results`, which training does not import.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .specs import ExperimentSpec

SOLVED = 195.0
"""CartPole-v0's reward threshold."""

FINAL_EPOCHS = 5
"""A run's final return is the mean average return of its last 5 epochs."""

CONSTANT_ACTION_RETURN = 11.0
"""The longest episode a constant action can give: pushing the cart the same way at every
step, CartPole-v0 falls after 8 to 11 steps from any of its start states (9.35 on average
over 20 000 of them)."""


@dataclass
class RunResult:
    """One run of one experiment with one seed."""

    tag: str
    spec_key: str
    seed: int
    average_return: list[float]
    actor_loss: list[float]
    critic_loss: list[float]
    env_steps: list[int]
    episode_returns: list[float]
    diverged_at: int | None
    """The epoch in which a loss became NaN or infinite (training stopped there),
    or None."""
    parameter_hash: str
    """SHA-256 of the final parameters' bytes."""
    wall_seconds: float = field(default=0.0, compare=False)
    """How long the run took; not part of :meth:`result_hash`."""
    replayed: bool = field(default=False, compare=False)
    """Taken from the book's stored results (:mod:`acteach.store`) instead of trained;
    not part of :meth:`to_dict` or :meth:`result_hash`."""

    @staticmethod
    def hash_parameters(parameters: np.ndarray) -> str:
        return hashlib.sha256(np.ascontiguousarray(parameters).tobytes()).hexdigest()

    def to_dict(self) -> dict:
        data = asdict(self)
        data.pop("replayed")
        return data

    @classmethod
    def from_dict(cls, data: dict) -> RunResult:
        names = {f.name for f in fields(cls)}
        missing = names - set(data) - {"wall_seconds", "replayed"}
        if missing:
            raise ValueError(f"run result lacks {', '.join(sorted(missing))}")
        return cls(**{name: data[name] for name in names if name in data})

    def result_hash(self) -> str:
        """SHA-256 of everything the run computed (metrics bit for bit, final parameters),
        not of its timing."""
        data = self.to_dict()
        data.pop("wall_seconds")
        for name in ("average_return", "actor_loss", "critic_loss", "episode_returns"):
            data[name] = [float(value).hex() for value in data[name]]
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()

    @property
    def epochs(self) -> int:
        return len(self.average_return)

    def final_return(self) -> float:
        """Mean average return over the last :data:`FINAL_EPOCHS` epochs (NaN for a run
        with no epoch)."""
        tail = self.average_return[-FINAL_EPOCHS:]
        return sum(tail) / len(tail) if tail else math.nan

    def solved(self) -> bool:
        """Success as the book counts it: the final return reaches 195 and the run did
        not diverge."""
        return self.diverged_at is None and self.final_return() >= SOLVED

    def epochs_to_solve(self) -> int | None:
        """Number of epochs until an epoch's average return first reached 195 (1-based),
        or None."""
        for epoch, value in enumerate(self.average_return, start=1):
            if value >= SOLVED:
                return epoch
        return None

    def return_at_steps(self, steps: int) -> float | None:
        """The average return of the epoch in which the run's environment steps reached
        ``steps``, or None."""
        return next((value for value, total in zip(self.average_return, self.env_steps)
                     if total >= steps), None)

    def collapsed_at(self) -> int | None:
        """The epoch (1-based) from which the run has *collapsed*, or None.

        A run has collapsed when its policy has fallen to what a constant action
        achieves and stays there: from that epoch to the end of training, at least
        the last :data:`FINAL_EPOCHS` epochs, no epoch's average return exceeds
        :data:`CONSTANT_ACTION_RETURN`. (A policy that prefers one action this strongly is
        nearly deterministic, so its gradient is nearly zero and it rarely escapes.)
        """
        start = len(self.average_return)
        while start > 0 and self.average_return[start - 1] <= CONSTANT_ACTION_RETURN:
            start -= 1
        return start + 1 if len(self.average_return) - start >= FINAL_EPOCHS else None

    def area_under_curve(self) -> float:
        """The mean over epochs of the average return: the area under the learning curve
        per epoch, which is comparable between experiments of different lengths (NaN for
        a run with no epoch)."""
        return (sum(self.average_return) / len(self.average_return) if self.average_return
                else math.nan)

    def after_solving(self) -> tuple[int, int, float] | None:
        """From the first epoch at or above 195 to the end: the epochs at or above 195,
        all those epochs, and the lowest average return among them; None for a run that
        never reached 195."""
        first = self.epochs_to_solve()
        if first is None:
            return None
        after = self.average_return[first - 1:]
        return sum(value >= SOLVED for value in after), len(after), min(after)


class RunLog:
    """One run's log as it trains, epoch by epoch, as the 2019 code logged it (2019
    behaviour: see the appendix *What the 2019 code did*), until ``max_epoch`` epochs or a
    NaN or infinite loss (the run has diverged: that epoch is not logged). Both agents
    keep their runs in one; ``on_epoch`` hears of every epoch done, or of the epochs a
    diverged run will not train."""

    def __init__(self, spec: ExperimentSpec, seed: int,
                 on_epoch: Callable[[int], None] | None = None) -> None:
        self.spec, self.seed, self.on_epoch = spec, seed, on_epoch
        self.average_return: list[float] = []
        self.actor_loss: list[float] = []
        self.critic_loss: list[float] = []
        self.env_steps: list[int] = []
        self.episode_returns: list[float] = []
        self.diverged_at: int | None = None
        self.parameter_hash: str | None = None
        self.started = time.perf_counter()
        self.wall_seconds = 0.0

    @property
    def running(self) -> bool:
        """Whether the run is not over yet (:meth:`finish` has not been called)."""
        return self.parameter_hash is None

    @property
    def epochs(self) -> int:
        return len(self.average_return)

    def epoch(self, returns: list[float], actor_loss: float, critic_loss: float,
              steps: int) -> bool:
        """Log an epoch: its episodes' returns, its updates' mean losses and its
        environment steps. Returns whether the run goes on; when it does not, the agent's
        final parameters are for :meth:`finish`."""
        if not (math.isfinite(actor_loss) and math.isfinite(critic_loss)):
            self.diverged_at = self.epochs
            self._progress(self.spec.max_epoch - self.epochs)
            return False
        self.episode_returns.extend(returns)
        self.average_return.append(sum(returns) / len(returns))
        self.actor_loss.append(actor_loss)
        self.critic_loss.append(critic_loss)
        self.env_steps.append((self.env_steps[-1] if self.env_steps else 0) + steps)
        self._progress(1)
        return self.epochs < self.spec.max_epoch

    def _progress(self, epochs: int) -> None:
        if self.on_epoch is not None and epochs:
            self.on_epoch(epochs)

    def finish(self, parameters: np.ndarray) -> None:
        """The run is over: keep the hash of its final parameters (one vector, laid out
        [actor head | trunk | critic head], each kernel in TF's (fan_in, fan_out) shape)
        and its time."""
        self.parameter_hash = RunResult.hash_parameters(parameters)
        self.wall_seconds = time.perf_counter() - self.started

    def result(self) -> RunResult:
        """The finished run's record."""
        if self.running:
            raise RuntimeError(f"{self.spec.tag} seed {self.seed} has not finished")
        return RunResult(tag=self.spec.tag, spec_key=self.spec.key(), seed=self.seed,
                         average_return=self.average_return, actor_loss=self.actor_loss,
                         critic_loss=self.critic_loss, env_steps=self.env_steps,
                         episode_returns=self.episode_returns,
                         diverged_at=self.diverged_at, parameter_hash=self.parameter_hash,
                         wall_seconds=self.wall_seconds)

"""Experiment specifications: what determines a run, as immutable, validated values
(the experiments themselves are in :mod:`acteach.experiments`).

A spec says everything that determines a run except the seed. Hyperparameters are the ones
the 2019 runs recorded in their ``config.txt`` files; the essay prints the same numbers.
The 2019 code's behaviours that a careful reimplementation might "fix" are collected
in :class:`Quirks`, whose defaults reproduce the 2019 runs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Literal

from .errors import SpecError

Algorithm = Literal["batch", "online"]
Network = Literal["split", "shared", "shared_lower"]
Target = Literal["monte_carlo", "bootstrap", "two_input"]
Activation = Literal["relu", "tanh", "leaky_relu"]

ALGORITHMS = ("batch", "online")
NETWORKS = ("split", "shared", "shared_lower")
TARGETS = ("monte_carlo", "bootstrap", "two_input")
ACTIVATIONS = ("relu", "tanh", "leaky_relu")
TERMINALS = ("done", "terminated", "never")
UPDATE_ORDERS = ("actor_first", "critic_first")
VALUE_HEADS = ("logits", "hidden")
INITS = ("glorot_uniform", "he_normal")


@dataclass(frozen=True)
class Quirks:
    """Behaviours of the 2019 code that are choices, some of them bugs (2019 behaviour:
    see the appendix *What the 2019 code did*, which shows where each one sits in the
    2019 source).

    Every default is the 2019 value, so a spec reproduces the published runs; each field
    names the corrected value, which later chapters switch on one at a time.
    """

    zero_bootstrap_at_chunk_end: bool = True
    """Online bootstrap agents: the last transition of every chunk bootstraps from 0,
    even when the chunk ends mid-episode because it reached ``batch_size`` transitions.
    Corrected: ``False``, the chunk's last transition bootstraps from V(s') unless
    the episode ended there."""

    terminal: Literal["done", "terminated", "never"] = "done"
    """What stops bootstrapping. ``"done"``: a pole fall *and* the 200-step time limit,
    as the batch and online agents did; right if the limit is part of the task, as
    CartPole-v0 defines it, but a critic that cannot see the clock cannot learn those
    values. ``"never"``: V(s') is used even after a fall, as the two-input agent did (a
    bug). ``"terminated"``, gymnasium's distinction, reads the limit as a cut of an
    endless task instead: only a real termination has value 0. That is another
    objective, not a repair of the first; ``CORRECTED`` takes it."""

    residual_gradient: bool = False
    """Two-input critic only: the critic loss (r + gamma V(s') - V(s))^2 is differentiated
    through V(s') as well (a residual-gradient TD loss). The 2019 OSTWO-H did this;
    the semi-gradient ``False`` is the textbook choice."""

    update_order: Literal["actor_first", "critic_first"] = "actor_first"
    """The batch and online agents step the actor with the pre-update critic,
    then fit the critic; the two-input agent fits the critic first and the actor then uses
    the updated critic."""

    value_head: Literal["logits", "hidden"] = "logits"
    """Shared network only: the value is a linear unit on the two action logits,
    so the critic loss moves the policy's logits layer. Corrected: ``"hidden"``,
    the value head sits on the last hidden layer."""

    cut_last_episode: bool = True
    """Batch agent only: episodes run to their end, their targets are computed on the
    whole episode, then the last one is cut so that the batch holds exactly ``batch_size``
    transitions. Corrected: ``False``, the batch keeps every transition of every episode
    it started."""

    refresh_targets: bool = False
    """Bootstrap targets only: the targets r + gamma V(s') are computed once and kept
    fixed over the ``critic_steps`` critic updates. ``True`` recomputes them with the
    current critic before every step."""

    normalize_advantage: bool = False
    """The advantage is used as it is. ``True`` standardises it over the (mini)batch."""

    leaky_relu_slope: float = 0.2
    """TensorFlow's default negative slope; PyTorch's default is 0.01."""

    init: Literal["glorot_uniform", "he_normal"] = "glorot_uniform"
    """Kernel initialisation at run time (Glorot-uniform, zero bias). The 2019
    repository's later HEAD uses He-normal, which did not produce the published runs."""

    def validate(self) -> None:
        _require_choice("quirks.terminal", self.terminal, TERMINALS)
        _require_choice("quirks.update_order", self.update_order, UPDATE_ORDERS)
        _require_choice("quirks.value_head", self.value_head, VALUE_HEADS)
        _require_choice("quirks.init", self.init, INITS)
        for name in ("zero_bootstrap_at_chunk_end", "residual_gradient",
                     "cut_last_episode", "refresh_targets", "normalize_advantage"):
            if not isinstance(getattr(self, name), bool):
                raise SpecError(f"quirks.{name} must be a bool, "
                                f"got {getattr(self, name)!r}")
        if not 0.0 < self.leaky_relu_slope < 1.0:
            raise SpecError("quirks.leaky_relu_slope must be in (0, 1), "
                            f"got {self.leaky_relu_slope!r}")


TWO_INPUT_2019 = Quirks(terminal="never", residual_gradient=True,
                        update_order="critic_first")
"""The two-input agent's own 2019 behaviour: no terminal mask, residual gradient,
critic before actor (2019 behaviour: see the appendix *What the 2019 code did*)."""

CORRECTED = Quirks(zero_bootstrap_at_chunk_end=False, terminal="terminated",
                   residual_gradient=False, update_order="actor_first",
                   value_head="hidden", cut_last_episode=False)
"""Every bug fixed, the time limit read as a cut of an endless task (``"terminated"``),
every design choice of the 2019 code kept (fixed targets, actor first, no
normalisation)."""


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment: everything that determines a run except its seed.

    Field names follow the essay's printouts; the 2019 names are given where they differ.
    """

    tag: str
    """The experiment's name in the essay, e.g. ``"BMCSP-A"``."""

    title: str
    """One line saying what the experiment is."""

    algorithm: Algorithm
    """``"batch"`` (essay Algorithm 1: collect, then learn) or ``"online"``
    (Algorithm 2: learn while acting)."""

    network: Network
    """``"split"`` actor and critic, one ``"shared"`` network, or ``"shared_lower"``:
    split heads on a shared first hidden layer."""

    target: Target
    """Critic target: ``"monte_carlo"`` reward-to-go, ``"bootstrap"`` r + gamma V(s')
    computed from stored values, or ``"two_input"``: the critic is evaluated on s and s'
    inside one computation."""

    gamma: float
    """Discount factor (2019: ``discout_factor``)."""

    batch_size: int
    """Batch: exact number of transitions per epoch. Online: chunk size, the number
    of steps between updates (2019: ``batch_size_in_ts``)."""

    max_epoch: int
    """Batch: number of collect-and-learn cycles. Online: number of stages of
    ``stage_size`` episodes."""

    actor_lr: float
    """Adam learning rate of the actor (2019: ``learning_rate``)."""

    critic_lr: float
    """Adam learning rate of the critic (2019: ``critic_learning_rate``)."""

    critic_steps: int
    """Critic updates per actor update, on the same data with fixed targets
    (2019: ``critique_loop_len``)."""

    hidden: tuple[int, ...]
    """Hidden layer sizes, the same for actor and critic
    (2019: ``theta_nn_h_layer_topo``)."""

    activation: Activation
    """Hidden-layer activation: ``"relu"``, ``"tanh"`` or ``"leaky_relu"``."""

    discounted: bool = True
    """Monte-Carlo target only: discounted (True) or plain (False) reward-to-go (2019:
    ``discounted_reward_to_go``)."""

    stage_size: int = 50
    """Online only: episodes per epoch, a logging unit (2019: ``stage_size_in_trj``)."""

    observation: str = ""
    """What the essay observed for this experiment, in its own words."""

    note: str = ""
    """Anything a reader should know about where these values come from."""

    quirks: Quirks = field(default_factory=Quirks)
    """The 2019 behaviours reproduced by this spec; see :class:`Quirks`."""

    env_id: str = "CartPole-v0"
    """Gymnasium environment: CartPole with a 200-step limit, solved at an average return
    of 195."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field whose value cannot describe
        a run."""
        if not isinstance(self.tag, str) or not self.tag.strip():
            raise SpecError(f"tag must be a non-empty string, got {self.tag!r}")
        _require_choice("algorithm", self.algorithm, ALGORITHMS)
        _require_choice("network", self.network, NETWORKS)
        _require_choice("target", self.target, TARGETS)
        _require_choice("activation", self.activation, ACTIVATIONS)
        if not _is_real(self.gamma) or not 0.0 < self.gamma <= 1.0:
            raise SpecError(f"gamma must be in (0, 1], got {self.gamma!r}")
        for name in ("batch_size", "max_epoch", "critic_steps", "stage_size"):
            value = getattr(self, name)
            if not _is_int(value) or value <= 0:
                raise SpecError(f"{name} must be a positive integer, got {value!r}")
        for name in ("actor_lr", "critic_lr"):
            value = getattr(self, name)
            if not _is_real(value) or not 0.0 < value < float("inf"):
                raise SpecError(f"{name} must be a positive finite number, "
                                f"got {value!r}")
        if not isinstance(self.hidden, tuple) or not self.hidden:
            raise SpecError("hidden must be a non-empty tuple of layer sizes, "
                            f"got {self.hidden!r}")
        if not all(_is_int(size) and size > 0 for size in self.hidden):
            raise SpecError(f"hidden must hold positive integers, got {self.hidden!r}")
        if not isinstance(self.discounted, bool):
            raise SpecError(f"discounted must be a bool, got {self.discounted!r}")
        if not isinstance(self.quirks, Quirks):
            raise SpecError(f"quirks must be a Quirks, got {type(self.quirks).__name__}")
        self.quirks.validate()
        if self.algorithm == "online" and self.target == "monte_carlo":
            raise SpecError("target 'monte_carlo' needs whole episodes: "
                            "it is only available with algorithm 'batch'")
        if self.quirks.residual_gradient and self.target != "two_input":
            raise SpecError("quirks.residual_gradient needs target 'two_input': "
                            "only that critic sees V(s') inside its loss")
        if self.env_id not in ("CartPole-v0", "CartPole-v1"):
            raise SpecError("env_id must be 'CartPole-v0' or 'CartPole-v1', "
                            f"got {self.env_id!r}")

    def replace(self, **changes: object) -> ExperimentSpec:
        """A copy with some fields changed (validated like any spec). ``quirks`` may be
        a dict of changes."""
        quirk_changes = changes.pop("quirks", None)
        if isinstance(quirk_changes, dict):
            changes["quirks"] = dataclasses.replace(self.quirks, **quirk_changes)
        elif quirk_changes is not None:
            changes["quirks"] = quirk_changes
        return dataclasses.replace(self, **changes)

    def quick(self) -> ExperimentSpec:
        """A small version for a demonstration in class (the notebooks' ``QUICK`` knob):
        a few short epochs."""
        if self.algorithm == "batch":
            return self.replace(max_epoch=min(self.max_epoch, 8),
                                batch_size=min(self.batch_size, 1000),
                                critic_steps=min(self.critic_steps, 40))
        return self.replace(max_epoch=min(self.max_epoch, 4),
                            stage_size=min(self.stage_size, 20))

    def to_dict(self) -> dict:
        """Plain data, as stored beside every result."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ExperimentSpec:
        data = dict(data)
        data["hidden"] = tuple(data["hidden"])
        data["quirks"] = Quirks(**data["quirks"])
        return cls(**data)

    def learning_fields(self) -> dict:
        """The fields that change what is computed (not the tag, title or prose)."""
        data = self.to_dict()
        for name in ("tag", "title", "observation", "note"):
            data.pop(name)
        return data

    def key(self) -> str:
        """A short hash of :meth:`learning_fields`: two specs that train identically share
        a key."""
        text = json.dumps(self.learning_fields(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _require_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise SpecError(f"{name} must be one of {', '.join(map(repr, choices))}; "
                        f"got {value!r}")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and value == value)

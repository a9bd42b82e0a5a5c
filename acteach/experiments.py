"""The essay's eight CartPole-v0 experiments, and the variants the book also runs, as
specs (:class:`~acteach.specs.ExperimentSpec`).

Kept apart from the schema in :mod:`acteach.specs` because training never reads it:
a run is determined by its spec's fields, which the spec's key hashes, so the titles
and notes below can be reworded without touching the code version of a single run.
"""

from __future__ import annotations

from .errors import UnknownExperimentError
from .specs import TWO_INPUT_2019, ExperimentSpec

_SPECS = (
    ExperimentSpec(
        tag="BMCSP-A",
        title="Batch, split network, discounted Monte-Carlo target",
        algorithm="batch", network="split", target="monte_carlo", discounted=True,
        gamma=0.99, batch_size=4000, max_epoch=30,
        actor_lr=1e-2, critic_lr=1e-2, critic_steps=80,
        hidden=(32, 32), activation="relu",
        observation=("Design with the fastest convergence. Also the most stable design "
                     "once it has converged."),
        note="The 2019 run folder is named BMCSPL-A.",
    ),
    ExperimentSpec(
        tag="BMCSPN-NoD-A",
        title="Batch, split network, undiscounted Monte-Carlo target",
        algorithm="batch", network="split", target="monte_carlo", discounted=False,
        gamma=0.99, batch_size=4000, max_epoch=30,
        actor_lr=1e-2, critic_lr=1e-2, critic_steps=80,
        hidden=(32, 32), activation="relu",
        observation=("The actor loss has more variance than the actor loss of the "
                     "discounted version."),
        note=("The essay's printout says 'Discounted reward to go: True', a copy of "
              "BMCSP-A's: the 2019 run edited the dict to discounted_reward_to_go=False "
              "(see the appendix What the 2019 code did), which is what makes it "
              "undiscounted. gamma=0.99 is recorded but unused. The 2019 run folder "
              "is BMCSPL-NoD-A."),
    ),
    ExperimentSpec(
        tag="BBSPL-A",
        title="Batch, split network, bootstrap target",
        algorithm="batch", network="split", target="bootstrap",
        gamma=0.9999, batch_size=3000, max_epoch=50,
        actor_lr=1e-2, critic_lr=1e-3, critic_steps=120,
        hidden=(16, 32, 64), activation="relu",
        observation=("Less stable than the Monte-Carlo target design. Both actor and "
                     "critic losses have a lot less variance than with the "
                     "Monte-Carlo target."),
    ),
    ExperimentSpec(
        tag="BSHA-A",
        title="Batch, shared network, small batch, bootstrap target",
        algorithm="batch", network="shared", target="bootstrap",
        gamma=0.999, batch_size=200, max_epoch=400,
        actor_lr=1e-3, critic_lr=1e-4, critic_steps=100,
        hidden=(60, 60), activation="leaky_relu",
        observation=("Fails to learn 4 times out of 5. Works only on tiny batches "
                     "(about one trajectory), with small hidden layers and a small "
                     "learning rate; extremely sensitive to hyperparameters."),
    ),
    ExperimentSpec(
        tag="OSPL-A",
        title="Online, split network (32, 32), bootstrap target",
        algorithm="online", network="split", target="bootstrap",
        gamma=0.999, batch_size=8, max_epoch=45,
        actor_lr=1e-4, critic_lr=5e-4, critic_steps=1,
        hidden=(32, 32), activation="relu",
        observation=("Difficult to stabilise; very sensitive to the learning rates, "
                     "discount factor, critic loop length and chunk size."),
    ),
    ExperimentSpec(
        tag="OSPL3L-A",
        title="Online, split network (16, 32, 256), bootstrap target",
        algorithm="online", network="split", target="bootstrap",
        gamma=0.999, batch_size=20, max_epoch=45,
        actor_lr=5e-5, critic_lr=5e-4, critic_steps=1,
        hidden=(16, 32, 256), activation="relu",
        observation=("Difficult to stabilise; very sensitive to the learning rates, "
                     "discount factor, critic loop length and chunk size."),
    ),
    ExperimentSpec(
        tag="OSHA-A",
        title="Online, shared network (32, 64, 256), bootstrap target",
        algorithm="online", network="shared", target="bootstrap",
        gamma=0.95, batch_size=10, max_epoch=45,
        actor_lr=3e-4, critic_lr=3e-4, critic_steps=2,
        hidden=(32, 64, 256), activation="tanh",
        observation=("Larger hidden layers work better with a shared network. "
                     "Fails to learn 2 times out of 5."),
        note=("The 2019 parameter-set name says nn16-32-256; the topology that ran is "
              "(32, 64, 256)."),
    ),
    ExperimentSpec(
        tag="OSTWO-H",
        title="Online, split network with a two-input critic (16, 32, 32)",
        algorithm="online", network="split", target="two_input",
        gamma=0.999, batch_size=5, max_epoch=25,
        actor_lr=1e-4, critic_lr=5e-4, critic_steps=1,
        hidden=(16, 32, 32), activation="relu", quirks=TWO_INPUT_2019,
        observation="(The essay reports no observation for this experiment.)",
        note=("The essay calls it a split network with a shared lower layer; the 2019 "
              "code has no shared layer: one critic is evaluated on s and s' (see the "
              "appendix What the 2019 code did). OSTWO-H-SL is the design as described."),
    ),
)

SPECS: dict[str, ExperimentSpec] = {spec.tag: spec for spec in _SPECS}
"""The essay's eight experiments, in the essay's order."""

VARIANTS: dict[str, ExperimentSpec] = {
    "OSTWO-H-SL": SPECS["OSTWO-H"].replace(
        tag="OSTWO-H-SL",
        title=("Online, split network with a shared lower layer (16 | 32, 32), "
               "two-input critic"),
        network="shared_lower",
        observation="",
        note=("OSTWO-H as the essay describes it: actor and critic heads (32, 32) on "
              "one shared first layer of 16 units; everything else as OSTWO-H ran."),
    ),
}
"""Designs beyond the eight published runs that the book also runs."""

ALIASES: dict[str, str] = {"BMCSPL-A": "BMCSP-A", "BMCSPL-NoD-A": "BMCSPN-NoD-A"}
"""The 2019 run-folder names of the two Monte-Carlo experiments."""


def get_spec(tag: str, quick: bool = False) -> ExperimentSpec:
    """The spec with this tag (or 2019 alias), or its :meth:`~ExperimentSpec.quick`
    version; :class:`~acteach.errors.UnknownExperimentError` (a ``KeyError``)
    listing the valid tags otherwise."""
    name = ALIASES.get(tag, tag)
    for specs in (SPECS, VARIANTS):
        if name in specs:
            return specs[name].quick() if quick else specs[name]
    raise UnknownExperimentError(f"unknown experiment tag {tag!r}; "
                                 f"valid tags: {', '.join(valid_tags())}")


def valid_tags() -> list[str]:
    return [*SPECS, *VARIANTS, *ALIASES]

"""Diagrams drawn from the package's own code, so that they are regenerated with the book
and cannot drift from it.

:func:`chunk_boundaries` asks :func:`acteach.a2c.online_chunk` which transitions
of an episode bootstrap from V(s_{t+1}); :func:`network_layouts` asks
:func:`acteach.a2c.make_agent` which dense layers each optimiser moves. Each returns
a matplotlib Figure.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Rectangle

from .a2c import Transition, make_agent, online_chunk
from .envs import OBSERVATION_SIZE
from .experiments import SPECS, VARIANTS
from .specs import ExperimentSpec

CHUNK_SHADES = ("#dbe8f6", "#fbe3cf")
BOOTSTRAP, CUT, ENDED = "0.45", "tab:red", "0.2"


def chunk_spans(episode_steps: int, batch_size: int) -> list[tuple[int, int]]:
    """The online agent's chunks of one episode as (first step, one past the last):
    it updates after every ``batch_size`` steps and at the episode's end, and starts
    a fresh chunk with every episode."""
    return [(start, min(start + batch_size, episode_steps))
            for start in range(0, episode_steps, batch_size)]


def bootstrap_masks(spec: ExperimentSpec, episode_steps: int) -> np.ndarray:
    """Per step of an episode that ends with a fall after ``episode_steps`` steps: 1 where
    the target r_t + gamma V(s_{t+1}) keeps V(s_{t+1}), 0 where the agent takes it as 0,
    chunk by chunk as the agent does."""
    still = np.zeros(OBSERVATION_SIZE, dtype=np.float32)
    steps = [Transition(still, 0, 1.0, still, terminated=t == episode_steps - 1,
                        truncated=False)
             for t in range(episode_steps)]
    return np.concatenate([online_chunk(steps[start:stop], spec).bootstrap_mask.numpy()
                           for start, stop
                           in chunk_spans(episode_steps, spec.batch_size)])


def _require_online_bootstrap(spec: ExperimentSpec) -> None:
    if spec.algorithm != "online" or spec.target != "bootstrap":
        raise ValueError("chunk_boundaries needs an online bootstrap spec (the "
                         f"chunk-end zero applies to no other agent); {spec.tag} is "
                         f"{spec.algorithm} with target {spec.target!r}")


def _draw_episode(axis, masks: np.ndarray, spans: list[tuple[int, int]],
                  title: str) -> None:
    """One row: a cell per transition, shaded by chunk, an arc t -> t+1 where the target
    uses V(s_{t+1}), and a 0 where it does not (red where the episode goes on)."""
    steps = len(masks)
    for number, (start, stop) in enumerate(spans):
        for t in range(start, stop):
            axis.add_patch(
                Rectangle((t - 0.45, 0.0), 0.9, 1.0, facecolor=CHUNK_SHADES[number % 2],
                          edgecolor="0.5", linewidth=0.6))
            axis.text(t, 0.5, str(t), ha="center", va="center", fontsize=7)
        axis.text((start + stop - 1) / 2, -0.35,
                  f"chunk {number + 1}: {stop - start} steps", ha="center", va="top",
                  fontsize=8)
        axis.annotate("update", (stop - 0.5, -0.05), (stop - 0.5, -0.95), ha="center",
                      va="top", fontsize=7, color="0.3",
                      arrowprops=dict(arrowstyle="->", color="0.3", linewidth=0.8))
    for t, mask in enumerate(masks):
        if mask:
            crossing = any(t == stop - 1 for _, stop in spans)
            axis.add_patch(
                FancyArrowPatch((t, 1.05), (t + 1, 1.05), connectionstyle="arc3,rad=-0.6",
                                arrowstyle="->", mutation_scale=7,
                                linewidth=1.6 if crossing else 0.7,
                                color="tab:green" if crossing else BOOTSTRAP))
        else:
            ended = t == steps - 1
            axis.text(t, 1.25, "0", ha="center", va="bottom", fontsize=10,
                      fontweight="bold", color=ENDED if ended else CUT)
            if not ended:
                axis.add_patch(
                    Rectangle((t - 0.45, 0.0), 0.9, 1.0, fill=False, edgecolor=CUT,
                              linewidth=1.8))
    axis.text(steps - 1, 1.85, "pole falls", ha="center", va="bottom", fontsize=7,
              color=ENDED)
    axis.set_xlim(-0.8, steps + 0.3)
    axis.set_ylim(-1.6, 2.4)
    axis.set_title(title, fontsize=9, loc="left")
    axis.axis("off")


def chunk_boundaries(spec: ExperimentSpec = SPECS["OSPL-A"],
                     episode_steps: int | None = None):
    """One episode of an online bootstrap agent cut into chunks
    of ``spec.batch_size`` steps, drawn twice: with the 2019 chunk-end zero
    (``quirks.zero_bootstrap_at_chunk_end=True``: every chunk's last transition bootstraps
    from 0, mid-episode too) and corrected (``False``: only the fall ends bootstrapping).
    ``episode_steps`` defaults to two and a half chunks. Returns the figure."""
    _require_online_bootstrap(spec)
    steps = (episode_steps if episode_steps is not None
             else 2 * spec.batch_size + max(1, spec.batch_size // 2))
    if not isinstance(steps, int) or steps < 1:
        raise ValueError("episode_steps must be a positive integer, "
                         f"got {episode_steps!r}")
    spans = chunk_spans(steps, spec.batch_size)
    figure, axes = plt.subplots(2, 1, figsize=(max(6.0, 0.42 * steps + 1.0), 4.4))
    rows = ((True, r"2019 (zero_bootstrap_at_chunk_end=True): each chunk's last target "
                   r"is $r_t + \gamma \cdot 0$"),
            (False, r"corrected (zero_bootstrap_at_chunk_end=False): "
                    r"$r_t + \gamma V(s_{t+1})$ across a chunk's end"))
    for axis, (quirk, title) in zip(axes, rows):
        masks = bootstrap_masks(
            spec.replace(quirks={"zero_bootstrap_at_chunk_end": quirk}), steps)
        _draw_episode(axis, masks, spans,
                      f"{spec.tag}, batch_size={spec.batch_size}. {title}")
    key = [
        Rectangle((0, 0), 1, 1, facecolor=CHUNK_SHADES[0], edgecolor="0.5",
                  linewidth=0.6),
        Line2D([], [], color=BOOTSTRAP, linewidth=0.8),
        Line2D([], [], color="tab:green", linewidth=1.6),
        Rectangle((0, 0), 1, 1, fill=False, edgecolor=CUT, linewidth=1.8)]
    figure.legend(key,
                  [r"step $t$: the transition $(s_t, a_t, r_t, s_{t+1})$",
                   r"its target uses $V(s_{t+1})$",
                   r"$V(s_{t+1})$ used across a chunk's end",
                   r"0 in place of $V(s_{t+1})$, the episode going on"],
                  loc="lower center", ncol=2, fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.1, 1, 1))
    return figure


OWNER_COLOURS = {"actor": "#9ecae1", "critic": "#fdae6b", "both": "#bcbddc"}
OWNER_LABELS = {"actor": "moved by the actor's Adam only",
                "critic": "moved by the critic's Adam only",
                "both": "moved by both Adams (each with its own state)"}
LAYOUT_SPECS = (SPECS["BMCSP-A"], SPECS["BSHA-A"],
                SPECS["BSHA-A"].replace(tag="BSHA-A, value_head=\"hidden\"",
                                        quirks={"value_head": "hidden"}),
                VARIANTS["OSTWO-H-SL"])


def layout_title(spec: ExperimentSpec) -> str:
    if spec.network == "split":
        return f"split ({spec.tag})"
    if spec.network == "shared_lower":
        return f"shared lower layer ({spec.tag})"
    head = ("on the two logits, as in 2019" if spec.quirks.value_head == "logits"
            else "on the last hidden layer")
    return f"shared, value {head} ({spec.tag})"


def layer_owners(spec: ExperimentSpec) -> dict[str, list[tuple[int, int, str]]]:
    """Per part of the network (trunk, actor head, critic head), its dense
    layers as (inputs, outputs, owner): which of the two optimisers that
    :func:`acteach.a2c.make_agent` builds steps that layer's parameters."""
    agent, actor_optimizer, critic_optimizer = make_agent(spec, seed=0)
    moved_by = [{id(p) for group in optimizer.param_groups for p in group["params"]}
                for optimizer in (actor_optimizer, critic_optimizer)]
    owners = {(True, False): "actor", (False, True): "critic", (True, True): "both"}
    return {name: [(layer.in_features, layer.out_features,
                    owners[tuple(id(layer.weight) in moved for moved in moved_by)])
                   for layer in agent.layers(part)]
            for name, part in (("trunk", agent.trunk), ("actor", agent.actor_head),
                               ("critic", agent.critic_head))}


def _box(axis, x: float, y: float, text: str, colour: str) -> None:
    axis.add_patch(
        Rectangle((x - 0.42, y - 0.3), 0.84, 0.6, facecolor=colour, edgecolor="0.35",
                  linewidth=0.8))
    axis.text(x, y, text, ha="center", va="center", fontsize=7.5)


def _link(axis, start: tuple[float, float], stop: tuple[float, float]) -> None:
    axis.add_patch(
        FancyArrowPatch((start[0] + 0.42, start[1]),
                        (stop[0] - 0.42, stop[1]), arrowstyle="->",
                        mutation_scale=8, linewidth=0.8, color="0.35",
                        shrinkA=0, shrinkB=0))


def layout_depth(spec: ExperimentSpec) -> int:
    """How many dense layers the longest path from the input to an output crosses."""
    parts = layer_owners(spec)
    return len(parts["trunk"]) + max(1, len(parts["actor"]), len(parts["critic"]))


def _draw_layout(axis, spec: ExperimentSpec, depth: int) -> None:
    """Input on the left, the trunk along the middle row, the actor head above it and the
    critic head below it, branching where the trunk ends; each dense layer a box coloured
    by the optimisers that move it."""
    parts = layer_owners(spec)
    _box(axis, 0, 0, f"s\n{OBSERVATION_SIZE} inputs", "white")
    end = (0, 0)
    for inputs, outputs, owner in parts["trunk"]:
        _box(axis, end[0] + 1, 0, f"dense\n{inputs}\u2192{outputs}", OWNER_COLOURS[owner])
        _link(axis, end, (end[0] + 1, 0))
        end = (end[0] + 1, 0)
    for name, row, output in (("actor", 1.0, r"$\pi(a|s)$"),
                              ("critic", -1.0, r"$\hat V(s)$")):
        previous = end
        for inputs, outputs, owner in parts[name]:
            position = (previous[0] + 1, row)
            _box(axis, *position, f"dense\n{inputs}\u2192{outputs}", OWNER_COLOURS[owner])
            _link(axis, previous, position)
            previous = position
        # no layer of its own: the output is the trunk's, straight above its last layer
        if previous == end:
            axis.annotate(output, (end[0], 0.3), (end[0], row), ha="center", va="center",
                          fontsize=10,
                          arrowprops=dict(arrowstyle="<-", color="0.35", linewidth=0.8,
                                          shrinkA=8, shrinkB=0))
            continue
        axis.text(previous[0] + 0.55, row, output, ha="left", va="center", fontsize=10)
    moved = {optimiser: sum((inputs + 1) * outputs for layers in parts.values()
                            for inputs, outputs, owner in layers
                            if owner in (optimiser, "both"))
             for optimiser in ("actor", "critic")}
    shared = sum((inputs + 1) * outputs for inputs, outputs, _ in parts["trunk"])
    axis.text(0, -1.45, f"parameters stepped by the actor's Adam: {moved['actor']}, "
              f"by the critic's: {moved['critic']}, by both: {shared}",
              ha="left", va="top", fontsize=7.5, color="0.25")
    axis.set_title(layout_title(spec), fontsize=9, loc="left")
    axis.set_xlim(-0.6, depth + 1.4)
    axis.set_ylim(-1.8, 1.5)
    axis.axis("off")


def network_layouts(specs: tuple[ExperimentSpec, ...] = LAYOUT_SPECS):
    """One panel per spec, by default the three layouts with both value heads of the
    shared one: split (BMCSP-A), shared with the 2019 value unit on the logits (BSHA-A)
    and on the last hidden layer, and a shared lower layer (OSTWO-H-SL). Each dense layer
    is coloured by the optimisers that step it. Returns the figure."""
    if not specs:
        raise ValueError("network_layouts needs at least one spec")
    columns = min(2, len(specs))
    rows = -(-len(specs) // columns)
    figure, axes = plt.subplots(rows, columns,
                                figsize=(6.2 * columns, 2.9 * rows + 0.5), squeeze=False)
    depth = max(map(layout_depth, specs))  # one scale for every panel: a box is a box
    for axis, spec in zip(axes.flat, specs):
        _draw_layout(axis, spec, depth)
    for axis in axes.flat[len(specs):]:
        axis.axis("off")
    key = [Rectangle((0, 0), 1, 1, facecolor=OWNER_COLOURS[owner], edgecolor="0.35")
           for owner in OWNER_COLOURS]
    figure.legend(key, list(OWNER_LABELS.values()), loc="lower center", ncol=3,
                  fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.5 / (2.9 * rows + 0.5), 1, 1))
    return figure

"""The readable agent (:mod:`acteach.a2c`) against the engine (:mod:`acteach.algorithms`).

Both compute the same formulas from the same random streams, but not with the same bits.
nn.Linear multiplies one matrix (``addmm``), the engine a batch of lanes (``baddbmm``),
and the BLAS library may sum a dot product's terms in another order for each; autograd
and the engine's hand-written backward pass evaluate the same gradient in different orders
too (a mean divides its sum by n, the engine multiplies each row by its weight 1/n).
Each operation agrees to a few float32 units in the last place, so one update agrees
to float32 rounding.

Whole runs agree as long as every action does. An action is the first one whose
cumulative probability exceeds the step's uniform draw, so it flips when the two
agents' probabilities, a few units in the last place apart after the first update,
fall on either side of a draw. The differences grow with every update, and a flip becomes
likely after a number of epochs that depends on the spec; from the first flip on, the two
runs play different episodes. The trajectory tests compare only epochs before that point,
with a margin.
"""

import contextlib
import dataclasses
import functools

import numpy as np
import pytest
import torch

from acteach import a2c
from acteach.algorithms import train as train_engine, update as engine_update
from acteach.collection import parallel_episodes, stack_block
from acteach.lanes import Lanes, make_agent as make_engine
from acteach.networks import Adam
from acteach.experiments import SPECS, VARIANTS
from acteach.specs import CORRECTED, INITS, TERMINALS, UPDATE_ORDERS, VALUE_HEADS, Quirks

ALL_SPECS = {**SPECS, **VARIANTS}
SEED = 3

ALTERNATIVES = {"terminal": TERMINALS, "update_order": UPDATE_ORDERS, "value_head": VALUE_HEADS, "init": INITS,
                "leaky_relu_slope": (0.2, 0.01)}
"""Every value a quirk can take (the booleans: both); 0.01 is PyTorch's default slope."""


def quirk_settings(tag):
    """The spec as it is, each quirk switched to each other value valid for the spec, and CORRECTED."""
    spec = ALL_SPECS[tag]
    yield "as specified", spec
    for field in dataclasses.fields(Quirks):
        for value in ALTERNATIVES.get(field.name, (False, True)):
            if value != getattr(spec.quirks, field.name):
                try:
                    yield f"{field.name}={value}", spec.replace(quirks={field.name: value})
                except ValueError:  # residual_gradient needs the two-input critic
                    continue
    yield "CORRECTED", spec.replace(quirks=CORRECTED)


CASES = [(tag, name) for tag in ALL_SPECS for name, _ in quirk_settings(tag)]

LOSS_RTOL, LOSS_ATOL = 1e-5, 1e-5
"""The losses logged before an update: sums of the same terms, rounded differently
(measured: relative 2e-7). The absolute part is for the actor loss on normalised
advantages, a sum whose terms nearly cancel (the advantages have mean 0): its rounding is
relative to the terms, not to the sum (measured: up to 9e-6)."""

ROUNDING, STEP_FRACTION = 1e-6, 0.05
"""In float32, the parameters after one update agree to ROUNDING plus STEP_FRACTION
of the update's largest move.

Most parameters agree to a few units in the last place (1e-7 or so). Adam divides each
gradient by its own running size, so where a gradient is itself a near-cancelling sum
its rounding is no longer small beside it, and the step can differ by a percent or two:
the residual gradient gamma dV(s')/dtheta - dV(s)/dtheta for s' close to s, or a ReLU unit
whose input is within rounding of 0 for one row (its gradient then counts that row in one
agent and not in the other). Over every case here and seeds 0-7 the largest difference
measured was 1.6% of the largest move."""

FLOAT64_ATOL, FLOAT64_ROWS = 1e-11, 300
"""In float64 the same update agrees to 5e-15 (measured over every case here):
the two compute the same formulas, and every float32 difference is rounding. A mistake
in what is computed (a target, a mask, the order of the steps, one critic step too few,
PyTorch's Adam for TF1's) shows at this tolerance even where Adam's first, sign-like step
hides it in float32. The formulas do not depend on the batch's length: the float64 updates
learn from a batch's first 300 rows, to keep them short."""


@contextlib.contextmanager
def default_dtype(dtype):
    previous = torch.get_default_dtype()
    torch.set_default_dtype(dtype)
    try:
        yield
    finally:
        torch.set_default_dtype(previous)


def engine_layers(net):
    """The engine's (kernel, bias) blocks, ``(lanes, fan_in, fan_out)`` and ``(lanes, 1, fan_out)``, in the order of
    its flat parameter vector (actor head, trunk, critic head): the order of :meth:`a2c.ActorCritic.layers`."""
    return [(kernel, bias) for part in (net.actor_head, net.trunk, net.critic_head) if part is not None
            for kernel, bias in zip(part.weights, part.biases)]


def copy_into_engine(agent, net):
    """The readable agent's parameters into every lane of the engine's network."""
    for (kernel, bias), layer in zip(engine_layers(net), agent.layers(), strict=True):
        kernel.copy_(layer.weight.detach().T.expand_as(kernel))
        bias.copy_(layer.bias.detach().expand_as(bias))


def engine_lane(net, lane=0):
    return net.by_lane(net.parameters)[lane]


def engine_rows(batch):
    """A readable batch as the rows of one lane of an engine block."""
    rows = {"obs": batch.obs, "next_obs": batch.next_obs, "actions": batch.actions, "rewards": batch.rewards,
            "bootstrap_mask": batch.bootstrap_mask}
    if batch.returns is not None:
        rows["returns"] = batch.returns
    return {name: column.numpy() for name, column in rows.items()}


@functools.cache
def readable_data(spec):
    """What the readable agent collects with its initial policy: the first batch, or the first episode's chunks."""
    agent, _, _ = a2c.make_agent(spec, SEED)
    env = a2c.make_env(spec)
    if spec.algorithm == "batch":
        return [a2c.collect_batch(env, agent, spec, SEED, first_episode=0)[0]]
    episode = list(a2c.run_episode(env, agent, SEED, 0))
    size = spec.batch_size
    return [a2c.online_chunk(episode[start:start + size], spec) for start in range(0, len(episode), size)]


def engine_data(spec):
    """:func:`readable_data` as the engine collects it: lane 0 of its first batch, or of its first episode's chunks
    (played without an update between them)."""
    if spec.algorithm == "batch":
        return [Lanes(spec, [SEED], parallel_episodes(spec.batch_size)).collect_batch()[0]]
    lanes = Lanes(spec, [SEED], slots=1)
    chunks = [lanes.play_chunk()]
    while not (lanes.player.terminated[0] or lanes.player.truncated[0]):
        lanes.log_chunk([0.0, 0.0], [0.0, 0.0])
        chunks.append(lanes.play_chunk())
    return chunks


def perturbed_agent(spec):
    """The run's initial networks with every parameter moved a little: biases are no longer zero, so a mix-up of
    the layout would show."""
    agent, actor_optimizer, critic_optimizer = a2c.make_agent(spec, SEED)
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for parameter in agent.parameters():
            parameter.add_(0.05 * torch.randn(parameter.shape, generator=generator, dtype=parameter.dtype))
    return agent, actor_optimizer, critic_optimizer


@pytest.mark.parametrize("tag", ALL_SPECS)
@pytest.mark.parametrize("init", INITS)
def test_initial_parameters_are_the_engines_bit_for_bit(tag, init):
    spec = ALL_SPECS[tag].replace(quirks={"init": init})
    agent, _, _ = a2c.make_agent(spec, SEED)
    net, _, _ = make_engine(spec, [SEED, SEED])
    assert torch.equal(a2c.flat_parameters(agent), engine_lane(net))


def test_the_tf1_adam_step_is_the_engines_bit_for_bit():
    generator = torch.Generator().manual_seed(1)
    parameter = torch.nn.Parameter(torch.randn(50, generator=generator))
    engine_parameters, engine_gradients = parameter.detach().clone(), torch.zeros(50)
    readable, engine = a2c.TF1Adam([parameter], lr=1e-2), Adam(engine_parameters, engine_gradients, lr=1e-2)
    for _ in range(5):
        parameter.grad = torch.randn(50, generator=generator) * 1e-3
        engine_gradients.copy_(parameter.grad)
        readable.step()
        engine.step()
    assert torch.equal(parameter.detach(), engine_parameters)


@pytest.mark.parametrize("tag, setting", CASES)
def test_batches_and_chunks_are_the_engines_bit_for_bit(tag, setting):
    """Which episodes make a batch, the cut, the Monte-Carlo targets, the chunks and every bootstrap mask."""
    spec = dict(quirk_settings(tag))[setting]
    readable, engine = readable_data(spec), engine_data(spec)
    assert len(readable) == len(engine)
    for batch, block in zip(readable, engine):
        rows = int((block.row_weights[0] > 0).sum())
        for name, column in engine_rows(batch).items():
            assert np.array_equal(column, getattr(block, name)[0, :rows].numpy()), name


def update_both(spec, batch, dtype):
    """One update of each agent, from the same (perturbed) parameters on ``batch``, computed in ``dtype``.

    Returns the parameters before, the readable agent's and the engine's after, and both agents' logged losses.
    """
    with default_dtype(dtype):
        batch = a2c.Batch(**{name: value.to(dtype) if value is not None and value.is_floating_point() else value
                             for name, value in vars(batch).items()})
        agent, actor_optimizer, critic_optimizer = perturbed_agent(spec)
        # Two lanes holding the same run: a block of one lane takes another path through the BLAS library.
        net, engine_actor, engine_critic = make_engine(spec, [SEED, SEED])
        copy_into_engine(agent, net)
        start = engine_lane(net).clone()
        assert torch.equal(a2c.flat_parameters(agent), start)
        losses = a2c.update(agent, actor_optimizer, critic_optimizer, batch, spec)
        rows = engine_rows(batch)
        block = stack_block([rows, rows], len(batch.obs))
        # The engine's row weights 1/n are float32; in float64 they would round its means at 1e-8.
        block = dataclasses.replace(block, row_weights=torch.full(block.row_weights.shape, 1.0 / len(batch.obs)))
        engine_losses = engine_update(net, engine_actor, engine_critic, block, spec)
    return start, a2c.flat_parameters(agent), engine_lane(net), losses, [engine_losses[0][0], engine_losses[1][0]]


@pytest.mark.parametrize("tag, setting", CASES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
def test_one_update_agrees_with_the_engine(tag, setting, dtype):
    spec = dict(quirk_settings(tag))[setting]
    chunks = readable_data(spec)
    for batch in (chunks[0], chunks[-1]) if len(chunks) > 1 else chunks:  # online: mid-episode and at its end
        if dtype == torch.float64:
            batch = a2c.Batch(**{name: None if value is None else value[:FLOAT64_ROWS]
                                 for name, value in vars(batch).items()})
        start, readable, engine, losses, engine_losses = update_both(spec, batch, dtype)
        if dtype == torch.float64:
            assert losses == pytest.approx(engine_losses, rel=FLOAT64_ATOL, abs=FLOAT64_ATOL)
            torch.testing.assert_close(readable, engine, rtol=0, atol=FLOAT64_ATOL)
        else:
            assert losses == pytest.approx(engine_losses, rel=LOSS_RTOL, abs=LOSS_ATOL)
            moved = (engine - start).abs().max().item()
            torch.testing.assert_close(readable, engine, rtol=0, atol=ROUNDING + STEP_FRACTION * moved)


AGREEING_EPOCHS = {"BMCSP-A": 3, "BMCSPN-NoD-A": 3, "BBSPL-A": 3, "BSHA-A": 10,
                   "OSPL-A": 2, "OSPL3L-A": 2, "OSHA-A": 2, "OSTWO-H": 2, "OSTWO-H-SL": 2}
"""Epochs compared per spec: at most a third of the fewest epochs the two agreed for
when the margins were set, in full-length runs of seeds 0-3 on the engine's earlier math
path (BMCSP-A 7-15, BMCSPN-NoD-A 7-14, BBSPL-A 7-19, BSHA-A 50-112, OSPL-A 30 to all 45,
OSPL3L-A 28-39, OSHA-A 7-27, OSTWO-H 7-16, OSTWO-H-SL 10-13); where the first epoch
that differs falls moves with the rounding, so the margin is wide. From that epoch on,
the two runs are different samples."""

@pytest.mark.parametrize("tag", ALL_SPECS)
def test_the_first_epochs_play_the_engines_episodes(tag):
    """The same episodes, exactly; and the first loss the batch agents log, computed before their first update
    from the same parameters, to the rounding of one evaluation. Later losses come from parameters that have
    drifted apart by the rounding of every update before them; how far depends on the run's trajectory, not on
    anything a tolerance could be derived from, so they are not compared here (one update is, above)."""
    spec = ALL_SPECS[tag].replace(max_epoch=AGREEING_EPOCHS[tag])
    readable = a2c.train(spec, SEED)
    engine, = train_engine(spec, [SEED])
    assert readable.episode_returns == engine.episode_returns
    assert readable.env_steps == engine.env_steps and readable.average_return == engine.average_return
    if spec.algorithm == "batch":
        for name in ("actor_loss", "critic_loss"):
            assert getattr(readable, name)[0] == pytest.approx(getattr(engine, name)[0], rel=LOSS_RTOL, abs=LOSS_ATOL)
    assert readable.tag == engine.tag and readable.spec_key == engine.spec_key and readable.diverged_at is None

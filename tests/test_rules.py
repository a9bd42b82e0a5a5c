"""The rules both agents follow (acteach.rules), pinned as data: what each rule gives for each setting."""

import numpy as np
import pytest
import torch

from acteach.rules import (ADVANTAGE_EPSILON, TRUNCATED_NORMAL_STD, Layout, initialize_kernel, layout,
                           standardized_advantages, stops_bootstrapping, zeroes_chunk_end)
from acteach.experiments import get_spec

OSHA = get_spec("OSHA-A")  # hidden (32, 64, 256)


@pytest.mark.parametrize(("spec", "expected"), [
    (get_spec("OSPL-A"), Layout(None, (4, 32, 32, 2), (4, 32, 32, 1), True)),
    (OSHA, Layout((4, 32, 64, 256, 2), None, (2, 1), False)),
    (OSHA.replace(quirks={"value_head": "hidden"}), Layout((4, 32, 64, 256), (256, 2), (256, 1), True)),
    (get_spec("OSTWO-H-SL"), Layout((4, 16), (16, 32, 32, 2), (16, 32, 32, 1), True)),
], ids=["split", "shared, 2019 value head", "shared, value head on the hidden layer", "shared_lower"])
def test_the_layout_of_each_network(spec, expected):
    assert layout(spec) == expected


@pytest.mark.parametrize(("terminal", "expected"), [
    ("done", [False, True, True, True]), ("terminated", [False, True, False, True]),
    ("never", [False, False, False, False])])
def test_where_the_bootstrap_stops_for_flags_and_arrays_alike(terminal, expected):
    spec = get_spec("OSPL-A").replace(quirks={"terminal": terminal})
    terminated, truncated = np.array([False, True, False, True]), np.array([False, False, True, True])
    assert stops_bootstrapping(spec, terminated, truncated).tolist() == expected
    assert [bool(stops_bootstrapping(spec, bool(a), bool(b))) for a, b in zip(terminated, truncated)] == expected


def test_only_the_2019_bootstrap_agent_zeroes_its_chunk_ends():
    online = get_spec("OSPL-A")
    assert zeroes_chunk_end(online)
    assert not zeroes_chunk_end(online.replace(quirks={"zero_bootstrap_at_chunk_end": False}))
    assert not zeroes_chunk_end(get_spec("OSTWO-H"))  # the two-input critic has no bootstrap target


def test_standardized_advantages_are_each_lanes_own_and_ignore_padding():
    advantages = torch.tensor([[1.0, 2.0, 3.0, 0.0], [5.0, 5.0, 7.0, 9.0]])
    weights = torch.tensor([[1 / 3, 1 / 3, 1 / 3, 0.0], [0.25] * 4])
    result = standardized_advantages(advantages, weights)
    for lane, rows in enumerate((3, 4)):
        real = advantages[lane, :rows].double()
        expected = (real - real.mean()) / (real.std(correction=0) + ADVANTAGE_EPSILON)
        torch.testing.assert_close(result[lane, :rows].double(), expected, rtol=1e-6, atol=1e-6)


def test_he_normal_kernels_keep_hes_variance_inside_their_cut():
    kernel = torch.empty(256, 512)
    initialize_kernel(kernel, "he_normal", torch.Generator().manual_seed(0))
    std = (2.0 / 256) ** 0.5
    assert kernel.abs().max() <= 2 * std / TRUNCATED_NORMAL_STD
    assert kernel.std().item() == pytest.approx(std, rel=0.02)


def test_glorot_kernels_fill_their_interval():
    kernel = torch.empty(64, 32)
    initialize_kernel(kernel, "glorot_uniform", torch.Generator().manual_seed(0))
    limit = (6.0 / (64 + 32)) ** 0.5
    assert kernel.abs().max() <= limit and kernel.abs().max() > 0.99 * limit

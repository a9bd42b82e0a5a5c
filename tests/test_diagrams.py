import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from acteach.diagrams import (bootstrap_masks, chunk_boundaries, chunk_spans, layer_owners,  # noqa: E402
                              network_layouts)
from acteach.experiments import SPECS, VARIANTS  # noqa: E402


def texts(figure):
    return [text.get_text() for axis in figure.axes for text in axis.texts]


def test_chunks_restart_with_each_episode_and_end_with_it():
    assert chunk_spans(20, 8) == [(0, 8), (8, 16), (16, 20)]
    assert chunk_spans(5, 5) == [(0, 5)]


def test_the_2019_zero_falls_on_every_chunk_end_and_the_corrected_one_only_on_the_fall():
    spec = SPECS["OSPL-A"]
    zeros_2019 = [t for t, mask in enumerate(bootstrap_masks(spec, 20)) if mask == 0]
    corrected = spec.replace(quirks={"zero_bootstrap_at_chunk_end": False})
    assert zeros_2019 == [7, 15, 19]
    assert [t for t, mask in enumerate(bootstrap_masks(corrected, 20)) if mask == 0] == [19]


def test_chunk_boundaries_draws_one_episode_twice_in_the_spec_chunk_size():
    figure = chunk_boundaries(SPECS["OSHA-A"], episode_steps=23)  # chunks of 10: 10, 10, 3
    labels = texts(figure)
    assert labels.count("chunk 2: 10 steps") == 2 and labels.count("chunk 3: 3 steps") == 2
    # step 0 in each row, then the zeros: 2019 two mid-episode ones and the fall, corrected the fall alone
    assert labels.count("0") == 2 + 3 + 1
    assert all("batch_size=10" in axis.get_title(loc="left") for axis in figure.axes)
    plt.close(figure)


def test_chunk_boundaries_rejects_agents_without_chunks_of_bootstrap_targets():
    with pytest.raises(ValueError, match="needs an online bootstrap spec.*BMCSP-A is batch"):
        chunk_boundaries(SPECS["BMCSP-A"])
    with pytest.raises(ValueError, match="episode_steps must be a positive integer"):
        chunk_boundaries(SPECS["OSPL-A"], episode_steps=0)


def test_layer_owners_follow_the_optimisers():
    shared = layer_owners(SPECS["BSHA-A"])
    assert [owner for *_, owner in shared["trunk"]] == ["both"] * 3 and shared["actor"] == []
    assert shared["critic"] == [(2, 1, "critic")]
    lower = layer_owners(VARIANTS["OSTWO-H-SL"])
    assert lower["trunk"] == [(4, 16, "both")] and lower["actor"][0] == (16, 32, "actor")
    split = layer_owners(SPECS["BMCSP-A"])
    assert split["trunk"] == [] and {owner for *_, owner in split["critic"]} == {"critic"}


def test_network_layouts_draws_a_panel_per_spec_with_its_sizes():
    odd = SPECS["BMCSP-A"].replace(tag="odd", hidden=(7, 9))
    figure = network_layouts((odd, SPECS["BSHA-A"].replace(hidden=(5,))))
    labels = texts(figure)
    assert {"dense\n4\u21927", "dense\n7\u21929", "dense\n9\u21922", "dense\n9\u21921"} <= set(labels)
    assert "dense\n5\u21922" in labels and "dense\n2\u21921" in labels
    # (4 + 1) 7 + (7 + 1) 9 + (9 + 1) 2 = 127 and, with one output, 117
    assert any("actor's Adam: 127, by the critic's: 117, by both: 0" in label for label in labels)
    plt.close(figure)
    figure = network_layouts()
    assert len([axis for axis in figure.axes if axis.get_title(loc="left")]) == 4
    plt.close(figure)
    with pytest.raises(ValueError, match="at least one spec"):
        network_layouts(())

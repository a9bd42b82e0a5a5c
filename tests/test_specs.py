import dataclasses

import pytest

from acteach.experiments import ALIASES, SPECS, VARIANTS, get_spec, valid_tags
from acteach.specs import TWO_INPUT_2019, ExperimentSpec, Quirks

# The 2019 config.txt values (behaviour specification, section 11).
TABLE = {
    #  tag:            algorithm, network, target, gamma, batch, epochs, actor lr, critic lr, critic steps, hidden, act
    "BMCSP-A":        ("batch", "split", "monte_carlo", 0.99, 4000, 30, 1e-2, 1e-2, 80, (32, 32), "relu"),
    "BMCSPN-NoD-A":   ("batch", "split", "monte_carlo", 0.99, 4000, 30, 1e-2, 1e-2, 80, (32, 32), "relu"),
    "BBSPL-A":        ("batch", "split", "bootstrap", 0.9999, 3000, 50, 1e-2, 1e-3, 120, (16, 32, 64), "relu"),
    "BSHA-A":         ("batch", "shared", "bootstrap", 0.999, 200, 400, 1e-3, 1e-4, 100, (60, 60), "leaky_relu"),
    "OSPL-A":         ("online", "split", "bootstrap", 0.999, 8, 45, 1e-4, 5e-4, 1, (32, 32), "relu"),
    "OSPL3L-A":       ("online", "split", "bootstrap", 0.999, 20, 45, 5e-5, 5e-4, 1, (16, 32, 256), "relu"),
    "OSHA-A":         ("online", "shared", "bootstrap", 0.95, 10, 45, 3e-4, 3e-4, 2, (32, 64, 256), "tanh"),
    "OSTWO-H":        ("online", "split", "two_input", 0.999, 5, 25, 1e-4, 5e-4, 1, (16, 32, 32), "relu"),
}
FIELDS = ("algorithm", "network", "target", "gamma", "batch_size", "max_epoch", "actor_lr", "critic_lr",
          "critic_steps", "hidden", "activation")


def test_the_eight_experiments_in_the_essays_order():
    assert list(SPECS) == list(TABLE)


@pytest.mark.parametrize("tag", TABLE)
def test_hyperparameters_as_run_in_2019(tag):
    spec = SPECS[tag]
    assert tuple(getattr(spec, name) for name in FIELDS) == TABLE[tag]
    assert spec.env_id == "CartPole-v0" and spec.stage_size == 50


def test_undiscounted_experiment_is_undiscounted_despite_the_printout():
    assert SPECS["BMCSP-A"].discounted is True
    spec = SPECS["BMCSPN-NoD-A"]
    assert spec.discounted is False
    assert "'Discounted reward to go: True'" in spec.note
    assert "discounted_reward_to_go=False" in spec.note


def test_every_spec_reproduces_2019_behaviour_by_default():
    for tag, spec in SPECS.items():
        assert spec.quirks == (TWO_INPUT_2019 if tag == "OSTWO-H" else Quirks())
    assert Quirks().terminal == "done" and Quirks().leaky_relu_slope == 0.2 and Quirks().init == "glorot_uniform"


def test_aliases_of_the_2019_folder_names():
    assert ALIASES == {"BMCSPL-A": "BMCSP-A", "BMCSPL-NoD-A": "BMCSPN-NoD-A"}
    assert get_spec("BMCSPL-A") is SPECS["BMCSP-A"]
    assert get_spec("BMCSPL-NoD-A") is SPECS["BMCSPN-NoD-A"]


def test_get_spec_quick_version():
    assert get_spec("BMCSPL-A", quick=True) == SPECS["BMCSP-A"].quick()
    assert get_spec("OSTWO-H-SL", quick=True) == VARIANTS["OSTWO-H-SL"].quick()


def test_the_design_as_described_differs_only_by_its_shared_lower_layer():
    published, described = SPECS["OSTWO-H"], VARIANTS["OSTWO-H-SL"]
    assert described.network == "shared_lower" and published.network == "split"
    assert described.learning_fields() | {"network": "split"} == published.learning_fields()


def test_unknown_tag_lists_the_valid_ones():
    with pytest.raises(KeyError, match="unknown experiment tag 'XYZ'; valid tags: BMCSP-A, "):
        get_spec("XYZ")
    assert set(valid_tags()) == set(SPECS) | set(VARIANTS) | set(ALIASES)


def test_specs_are_immutable_and_keyed_by_what_they_compute():
    spec = SPECS["OSPL-A"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.gamma = 0.5
    assert spec.replace(tag="renamed", note="x").key() == spec.key()
    assert spec.replace(gamma=0.5).key() != spec.key()
    assert spec.replace(quirks={"terminal": "terminated"}).key() != spec.key()
    assert ExperimentSpec.from_dict(spec.to_dict()) == spec


@pytest.mark.parametrize("field, value, message", [
    ("gamma", 0.0, "gamma must be in \\(0, 1\\]"),
    ("gamma", 1.5, "gamma must be in"),
    ("gamma", float("nan"), "gamma must be in"),
    ("batch_size", 0, "batch_size must be a positive integer"),
    ("batch_size", 2.5, "batch_size must be a positive integer"),
    ("max_epoch", -3, "max_epoch must be a positive integer"),
    ("critic_steps", 0, "critic_steps must be a positive integer"),
    ("stage_size", 0, "stage_size must be a positive integer"),
    ("actor_lr", 0.0, "actor_lr must be a positive finite number"),
    ("critic_lr", -1e-3, "critic_lr must be a positive finite number"),
    ("critic_lr", float("inf"), "critic_lr must be a positive finite number"),
    ("hidden", (), "hidden must be a non-empty tuple"),
    ("hidden", (32, 0), "hidden must hold positive integers"),
    ("hidden", [32], "hidden must be a non-empty tuple"),
    ("network", "tree", "network must be one of 'split', 'shared', 'shared_lower'; got 'tree'"),
    ("target", "td(lambda)", "target must be one of"),
    ("algorithm", "async", "algorithm must be one of"),
    ("activation", "gelu", "activation must be one of"),
    ("env_id", "Pong-v5", "env_id must be"),
])
def test_bad_values_are_rejected_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        SPECS["OSPL-A"].replace(**{field: value})


@pytest.mark.parametrize("changes, message", [
    ({"quirks": {"terminal": "sometimes"}}, "quirks.terminal must be one of"),
    ({"quirks": {"update_order": "random"}}, "quirks.update_order must be one of"),
    ({"quirks": {"value_head": "tail"}}, "quirks.value_head must be one of"),
    ({"quirks": {"init": "zeros"}}, "quirks.init must be one of"),
    ({"quirks": {"leaky_relu_slope": 0.0}}, "quirks.leaky_relu_slope must be in"),
    ({"quirks": {"refresh_targets": "yes"}}, "quirks.refresh_targets must be a bool"),
    ({"quirks": {"residual_gradient": True}}, "residual_gradient needs target 'two_input'"),
    ({"target": "monte_carlo"}, "only available with algorithm 'batch'"),
])
def test_inconsistent_choices_are_rejected(changes, message):
    with pytest.raises(ValueError, match=message):
        SPECS["OSPL-A"].replace(**changes)


def test_error_messages_are_one_line():
    with pytest.raises(ValueError) as error:
        SPECS["OSPL-A"].replace(gamma=2)
    assert "\n" not in str(error.value)

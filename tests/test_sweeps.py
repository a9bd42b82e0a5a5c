import dataclasses
import os
import re
import subprocess
import sys

import pytest

from acteach import runner
from acteach.algorithms import train
from acteach.cache import cache_path, cache_run, load_cached
from acteach.cli import main
from acteach.experiments import SPECS, get_spec
from acteach.specs import CORRECTED
from acteach.studies import (DETAILS_CI, QUIRK_FIELDS, SENSITIVITY, SENSITIVITY_CI, affects, details, sensitivity,
                             study, switched)
from acteach.sweeps import Sweep, format_value, grid, one_at_a_time, parse_axis, point
from tests.fakes import fake_result

OSPL = get_spec("OSPL-A")
TINY = OSPL.replace(max_epoch=2, stage_size=5)


def test_a_grid_is_every_combination_under_readable_tags():
    sweep = grid(OSPL, {"actor_lr": [1e-4, 3e-4], "quirks.init": ["glorot_uniform", "he_normal"]}, seeds=[0, 1, 2])
    assert [each.spec.tag for each in sweep.points] == [
        "OSPL-A[actor_lr=1e-4,init=glorot_uniform]", "OSPL-A[actor_lr=1e-4,init=he_normal]",
        "OSPL-A[actor_lr=3e-4,init=glorot_uniform]", "OSPL-A[actor_lr=3e-4,init=he_normal]"]
    assert sweep.runs == 12
    changed = sweep.points[3].spec
    assert changed.actor_lr == 3e-4 and changed.quirks.init == "he_normal" and changed.critic_lr == OSPL.critic_lr
    assert changed.learning_fields() == OSPL.replace(actor_lr=3e-4, quirks={"init": "he_normal"}).learning_fields()


def test_one_at_a_time_holds_the_base_experiment_once_under_its_own_tag():
    sweep = one_at_a_time(OSPL, {"gamma": [0.99, 0.999], "batch_size": [4, 8, 16]})
    assert [each.spec.tag for each in sweep.points] == ["OSPL-A[gamma=0.99]", "OSPL-A", "OSPL-A[batch_size=4]",
                                                       "OSPL-A[batch_size=16]"]
    assert sweep.points[1].spec == OSPL and sweep.seeds == runner.BOOK_SEEDS


def test_points_that_train_the_same_runs_are_merged():
    sweep = Sweep("twice", (point(OSPL, {"gamma": 0.9}), point(OSPL, {"gamma": 0.9}), point(OSPL)))
    assert [each.spec.tag for each in sweep.points] == ["OSPL-A[gamma=0.9]", "OSPL-A"]
    assert sweep.find(OSPL.replace(tag="anything")).spec.tag == "OSPL-A"
    with pytest.raises(KeyError, match=r"sweep 'twice' has no point that trains OSPL-A\[gamma=0.5\]"):
        sweep.find(point(OSPL, {"gamma": 0.5}).spec)


@pytest.mark.parametrize("axes, message", [
    ({"actr_lr": [1e-3]}, "unknown field 'actr_lr'; fields: algorithm"),
    ({"quirks.terminall": ["done"]}, "unknown field 'quirks.terminall'; fields: zero_bootstrap_at_chunk_end"),
    ({"net.gamma": [0.9]}, "unknown field 'net.gamma'"),
    ({"tag": ["X"]}, "unknown field 'tag'"),
    ({"gamma": [0.9, 1.5]}, r"sweep point OSPL-A\[gamma=1.5\]: gamma must be in \(0, 1\], got 1.5"),
    ({"batch_size": [2.5]}, "batch_size must be a positive integer, got 2.5"),
    ({"quirks.terminal": ["sometimes"]}, "quirks.terminal must be one of"),
    ({"quirks.residual_gradient": [True]}, "quirks.residual_gradient needs target 'two_input'"),
])
def test_a_bad_sweep_names_the_field_before_anything_trains(cache, monkeypatch, axes, message):
    monkeypatch.setattr(runner, "_train_all", lambda *args: pytest.fail("a bad sweep must not train"))
    with pytest.raises(ValueError, match=message):
        grid(OSPL, axes).run()
    assert not cache.exists()


def test_bad_seeds_are_refused_when_the_sweep_is_made():
    with pytest.raises(ValueError, match="non-negative integers"):
        grid(OSPL, {"gamma": [0.9]}, seeds=[0, -1])


def test_axes_are_read_as_the_type_of_the_field():
    assert parse_axis("actor_lr=1e-4,3e-4", OSPL) == ("actor_lr", (1e-4, 3e-4))
    assert parse_axis("batch_size=4,16", OSPL) == ("batch_size", (4, 16))
    assert parse_axis("hidden=32x32,16x32x64", OSPL) == ("hidden", ((32, 32), (16, 32, 64)))
    assert parse_axis("quirks.refresh_targets=true,False", OSPL) == ("quirks.refresh_targets", (True, False))
    assert parse_axis("quirks.terminal=terminated", OSPL) == ("quirks.terminal", ("terminated",))
    for text, message in [("gamma", "FIELD=VALUE"), ("gamma=", "FIELD=VALUE"), ("batch_size=4.5", "an integer"),
                          ("quirks.cut_last_episode=yes", "true or false"), ("hidden=32,x", "sizes like 32x32"),
                          ("speed=1", "unknown field 'speed'")]:
        with pytest.raises(ValueError, match=message):
            parse_axis(text, OSPL)


@pytest.mark.parametrize("value, text", [(3e-4, "3e-4"), (1.5e-5, "1.5e-5"), (1.5e-3, "1.5e-3"), (0.999, "0.999"),
                                         (0.01, "0.01"),
                                         (1.0, "1"), (200, "200"), (True, "True"), ((16, 32), "16x32"),
                                         ("he_normal", "he_normal")])
def test_values_are_short_in_tags(value, text):
    assert format_value(value) == text


def test_a_sweep_runs_through_the_same_cache_and_says_how_many_runs_and_how_long(cache):
    cache_run(TINY, fake_result(TINY, 0))  # the base point is the base experiment: its cached run is used
    sweep = one_at_a_time(TINY, {"actor_lr": [TINY.actor_lr, 1e-3]}, seeds=[0, 1])
    lines = []
    results = sweep.run(workers=2, echo=lines.append)
    assert lines[0] == f"sweep {sweep.name}: 2 specs x 2 seeds = 4 runs, 3 to train"
    assert lines[1].startswith(f"sweep {sweep.name}: 4 runs ready, 3 trained in ") and lines[1].endswith(" s")
    assert results["OSPL-A"].runs[0].parameter_hash == "fake"
    changed = sweep.points[1].spec
    assert load_cached(changed, 1) == results["OSPL-A[actor_lr=1e-3]"].runs[1]
    assert cache_path(changed, 1).parent.name == "OSPL-A[actor_lr=1e-3]"
    assert sweep.missing() == 0


def test_the_detail_study_switches_each_field_that_reaches_the_experiment():
    full = details()
    assert len(full.sweep.points) == 58 and len(full.effects) == 52
    for effect in full.effects:
        spec = SPECS[effect.experiment]
        changed = full.sweep.find(point(spec, effect.changes).spec).spec
        assert changed.tag == effect.tag
        if effect.name == "CORRECTED":
            assert all(affects(path.removeprefix("quirks."), spec) for path, _ in effect.changes)
            assert all(getattr(changed.quirks, field) == getattr(CORRECTED, field)
                       for field in QUIRK_FIELDS if affects(field, spec))
        else:
            assert affects(effect.name, spec)
            assert effect.changes == ((f"quirks.{effect.name}", switched(effect.name, spec)),)
    names = {(effect.experiment, effect.name) for effect in full.effects}
    assert ("BBSPL-A", "refresh_targets") in names and ("BSHA-A", "value_head") in names
    assert ("OSPL-A", "refresh_targets") not in names  # one critic step: nothing to refresh
    assert {name for experiment, name in names if experiment == "OSTWO-H"} == {
        "terminal", "residual_gradient", "update_order", "normalize_advantage", "init", "CORRECTED"}
    assert full.sweep.find(point(SPECS["OSTWO-H"], {"quirks.update_order": "actor_first"}).spec)
    # BMCSP-A's only correction is its batch cut: its CORRECTED runs are those runs
    corrected = next(e for e in full.effects if e.experiment == "BMCSP-A" and e.name == "CORRECTED")
    assert corrected.tag == "BMCSP-A[cut_last_episode=False]"


def test_switched_values_are_the_corrected_or_the_documented_alternative():
    assert switched("terminal", SPECS["OSPL-A"]) == "terminated"
    assert switched("update_order", SPECS["OSPL-A"]) == "critic_first"
    assert switched("update_order", SPECS["OSTWO-H"]) == "actor_first"
    assert switched("leaky_relu_slope", SPECS["BSHA-A"]) == 0.01
    assert switched("terminal", SPECS["OSPL-A"].replace(quirks=CORRECTED)) == "done"
    with pytest.raises(ValueError, match="no other value"):
        switched("residual_gradient", SPECS["OSPL-A"])
    with pytest.raises(ValueError, match="unknown Quirks field"):
        affects("terminus", SPECS["OSPL-A"])


def test_the_sensitivity_study_has_five_values_around_each_essay_value():
    full = sensitivity()
    for tag, axes in SENSITIVITY.items():
        for field, values in axes.items():
            assert len(values) >= 5 and getattr(SPECS[tag], field) in values
            assert list(values) == sorted(values)
    assert set(SENSITIVITY["OSPL-A"]) == {"actor_lr", "critic_lr", "gamma", "critic_steps", "batch_size"}
    assert set(SENSITIVITY["OSPL3L-A"]) == set(SENSITIVITY["OSPL-A"])
    assert max(SENSITIVITY["BSHA-A"]["batch_size"]) >= 4000
    assert len(full.effects) == 46 and len(full.sweep.points) == 49


def test_the_ci_subsets_are_parts_of_the_full_studies():
    for name in ("details", "sensitivity"):
        subset, whole = study(name), study(name, full=True)
        assert {e.tag for e in subset.effects} < {e.tag for e in whole.effects}
        assert subset.sweep.name == f"{name} (CI subset)" and whole.sweep.name == name
    assert set(DETAILS_CI) < set(SPECS) and set(SENSITIVITY_CI) <= set(SENSITIVITY)
    quick = study("details", quick=True)
    assert all(each.spec.max_epoch <= 8 for each in quick.sweep.points)
    with pytest.raises(ValueError, match="unknown study 'detail'"):
        study("detail")


def _tiny(spec):
    """A few updates of ``spec``, keeping what decides which quirks reach it (critic loop > 1 or not)."""
    if spec.algorithm == "batch":
        return spec.replace(max_epoch=2, batch_size=120, critic_steps=min(spec.critic_steps, 3))
    return spec.replace(max_epoch=1, stage_size=4)


def _computed(spec):
    """What two runs of ``spec`` computed, bit for bit, whatever spec they are filed under."""
    return [dataclasses.replace(run, spec_key="").result_hash() for run in train(spec, [0, 1])]


@pytest.mark.parametrize("tag", list(SPECS))
def test_a_quirk_that_does_not_reach_an_experiment_changes_none_of_its_bits(tag):
    spec = _tiny(SPECS[tag])
    reference = _computed(spec)
    for field in QUIRK_FIELDS:
        if affects(field, spec):
            continue
        try:
            changed = spec.replace(quirks={field: switched(field, spec)})
        except ValueError:  # a value this experiment cannot take (the residual gradient off the two-input critic)
            continue
        assert _computed(changed) == reference, field


def test_a_quirk_that_reaches_an_experiment_changes_its_runs():
    for tag, field in [("BBSPL-A", "refresh_targets"), ("BSHA-A", "value_head"), ("BSHA-A", "leaky_relu_slope"),
                       ("OSPL-A", "zero_bootstrap_at_chunk_end"), ("OSTWO-H", "residual_gradient"),
                       ("BMCSP-A", "cut_last_episode")]:
        spec = _tiny(SPECS[tag])
        changed = spec.replace(quirks={field: switched(field, spec)})
        assert _computed(changed) != _computed(spec), (tag, field)


def test_cli_lists_a_study_without_training(cache, capsys, monkeypatch):
    monkeypatch.setattr(runner, "_train_all", lambda *args: pytest.fail("--list must not train"))
    assert main(["sweep", "details", "--full", "--list", "--seeds", "0", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "sweep details: 58 specs x 2 seeds = 116 runs, 116 to train"
    assert lines[1:4] == ["BMCSP-A", "BMCSP-A[update_order=critic_first]", "BMCSP-A[cut_last_episode=False]"]


def test_cli_sweeps_a_grid_and_prints_a_line_per_point(cache):
    done = subprocess.run([sys.executable, "-m", "acteach", "sweep", "OSPL-A", "actor_lr=1e-4,1e-3", "--seeds", "0",
                           "1"], capture_output=True, text=True, env=_quick_env(cache))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "sweep OSPL-A over actor_lr: 2 specs x 2 seeds = 4 runs, 4 to train"
    assert lines[2].startswith("OSPL-A[actor_lr=1e-4]: ") and lines[3].startswith("OSPL-A[actor_lr=1e-3]: ")
    assert len(list(cache.rglob("*.json"))) == 4


@pytest.mark.parametrize("argv, message", [
    (["OSPL-A", "gamma=0.9,2"], r"acteach: error: sweep point OSPL-A\[gamma=2\]: gamma must be in \(0, 1\]"),
    (["OSPL-A", "gama=0.9"], "acteach: error: unknown field 'gama'; fields: "),
    (["OSPL-A"], "acteach: error: sweep OSPL-A needs at least one FIELD=VALUES"),
    (["NOPE", "gamma=0.9"], "acteach: error: unknown experiment tag 'NOPE'"),
    (["details", "gamma=0.9"], "acteach: error: the study details takes no FIELD=VALUES"),
])
def test_cli_bad_sweeps_are_one_line_errors(cache, argv, message):
    done = subprocess.run([sys.executable, "-m", "acteach", "sweep", *argv], capture_output=True, text=True,
                          env=_quick_env(cache))
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1
    assert re.match(message, done.stderr)
    assert not cache.exists()


def _quick_env(cache):
    return dict(os.environ, ACTEACH_CACHE=str(cache), ACTEACH_QUICK="1")


def test_points_are_plain_frozen_data():
    each = point(OSPL, {"gamma": 0.9})
    with pytest.raises(dataclasses.FrozenInstanceError):
        each.changes = ()
    assert each.base == OSPL and each.changes == (("gamma", 0.9),)


def test_the_modules_example_gives_what_it_shows():
    import doctest

    from acteach import sweeps

    outcome = doctest.testmod(sweeps)
    assert outcome.attempted > 0 and outcome.failed == 0

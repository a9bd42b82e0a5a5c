import math

import pytest

from acteach.record import RunResult
from acteach.results import ExperimentResults, after_solving_text, returns_at_steps_text
from acteach.experiments import SPECS
from tests.fakes import run_with


def test_final_return_and_success():
    run = run_with([10, 100, 190, 196, 200, 200, 199, 190])
    assert run.final_return() == pytest.approx((196 + 200 + 200 + 199 + 190) / 5)
    assert run.solved()
    assert run.epochs_to_solve() == 4
    assert not run_with([190] * 10).solved() and run_with([190] * 10).epochs_to_solve() is None
    assert not run_with([200] * 10, diverged_at=10).solved()
    assert math.isnan(run_with([]).final_return())


def test_result_hash_covers_numbers_not_timing():
    first, second = run_with([1.0, 2.0]), run_with([1.0, 2.0])
    second.wall_seconds = 99.0
    assert first.result_hash() == second.result_hash()
    third = run_with([1.0, 2.0 + 1e-15])
    assert third.result_hash() != first.result_hash()


def test_round_trip_through_plain_data():
    run = run_with([1.5, 2.5], seed=3)
    assert RunResult.from_dict(run.to_dict()) == run
    with pytest.raises(ValueError, match="lacks"):
        RunResult.from_dict({"tag": "x"})


def test_experiment_summary():
    runs = [run_with([200] * 6, seed=0), run_with([20] * 6, seed=1), run_with([10, 196, 197, 198, 199, 200], seed=2)]
    results = ExperimentResults(SPECS["BMCSP-A"], runs)
    summary = results.summary()
    assert summary["successes"] == 2 and summary["runs"] == 3
    assert summary["epochs_to_195"] == [1, None, 2]
    assert summary["final_return"] == [200.0, 20.0, 198.0]
    text = results.summary_text()
    assert text.splitlines()[0].startswith("BMCSP-A: 2/3 runs solved (95% interval")
    assert "     1          20.0              -      no" in text


def with_steps(run, env_steps):
    run.env_steps = list(env_steps)
    return run


def test_return_at_steps_is_the_epoch_that_reached_them():
    run = with_steps(run_with([20, 50, 120, 200]), [100, 300, 600, 1000])
    assert [run.return_at_steps(steps) for steps in (1, 100, 101, 600, 1000, 1001)] == [20, 20, 50, 120, 200, None]


def test_after_solving_counts_from_the_first_epoch_at_195():
    assert run_with([20, 196, 150, 200, 190]).after_solving() == (2, 4, 150)
    assert run_with([20, 194.9]).after_solving() is None


def test_tables_of_the_notebooks():
    spec = SPECS["BMCSP-A"]
    runs = [with_steps(run_with([20, 100, 200], seed=0), [10, 30, 60]),
            with_steps(run_with([30, 196], seed=1), [20, 40])]
    experiment = ExperimentResults(spec, runs)
    assert returns_at_steps_text([experiment], milestones=(10, 40, 100)).splitlines() == [
        f"{'':<13}{'10 steps':>17}{'40 steps':>17}{'100 steps':>17}",
        f"{'BMCSP-A':<13}{'25.0':>17}{'198.0':>17}{'-':>17}",
    ]
    runs[1].env_steps = [20, 30]
    only_one = returns_at_steps_text([experiment], milestones=(40,)).splitlines()[1]
    assert only_one == f"{'BMCSP-A':<13}{'200.0 (1 of 2)':>17}"
    assert after_solving_text([experiment]).splitlines() == [
        f"{'':<13}{'seed 0':>15}{'seed 1':>15}",
        f"{'BMCSP-A':<13}{'1/1 200.0':>15}{'1/1 196.0':>15}",
    ]


def test_collapse_needs_the_constant_action_floor_to_the_end():
    fallen = run_with([22.0, 15.0, 10.1, 9.4, 9.3, 9.5, 9.6])
    assert fallen.collapsed_at() == 3
    assert run_with([13.8, 9.5, 9.4, 9.3, 9.5, 9.9, 11.2, 60.0, 190.0]).collapsed_at() is None  # it recovered
    assert run_with([30.0, 40.0, 9.4, 9.4, 9.4, 9.4]).collapsed_at() is None  # 4 epochs: not yet "stays there"
    assert run_with([9.4] * 5).collapsed_at() == 1
    assert run_with([]).collapsed_at() is None


def test_area_under_curve_is_the_mean_return_per_epoch():
    assert run_with([10.0, 20.0, 60.0]).area_under_curve() == pytest.approx(30.0)
    assert math.isnan(run_with([]).area_under_curve())

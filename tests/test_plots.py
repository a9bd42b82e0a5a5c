import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from acteach.original import load_2019_all  # noqa: E402
from acteach.plots import (mean_band, metric_matrix, plot_against_2019, plot_comparison,  # noqa: E402
                           plot_experiment, plot_five_seeds, plot_forest, plot_profiles, run_band)
from acteach.results import ExperimentResults  # noqa: E402
from acteach.experiments import get_spec  # noqa: E402
from tests.fakes import run_with  # noqa: E402


def experiment(tag="BMCSP-A"):
    runs = [run_with([10, 50, 120, 190, 200], seed=0), run_with([10, 30, 60], seed=1, diverged_at=3),
            run_with([20, 60, 150, 200, 200], seed=2)]
    return ExperimentResults(get_spec(tag), runs)


def test_metric_matrix_pads_runs_that_stopped():
    matrix = metric_matrix(experiment(), "average_return")
    assert matrix.shape == (3, 5) and np.isnan(matrix[1, 3:]).all()
    assert metric_matrix(experiment(), "env_steps")[0].tolist() == [1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match="metric must be one of"):
        metric_matrix(experiment(), "entropy")


def test_mean_band_brackets_the_mean_and_is_seeded():
    mean, low, high = mean_band(metric_matrix(experiment(), "average_return"))
    assert mean[0] == pytest.approx(40 / 3) and mean[4] == pytest.approx(200)
    assert (low <= mean + 1e-9).all() and (mean <= high + 1e-9).all()
    assert np.array_equal(low, mean_band(metric_matrix(experiment(), "average_return"))[1])


def test_plot_experiment_draws_three_panels_with_per_seed_lines():
    figure = plot_experiment(experiment())
    axes = figure.axes
    assert [axis.get_ylabel() for axis in axes] == ["average return", "actor loss", "critic loss"]
    assert len(axes[0].lines) == 3 + 1 + 1  # seeds, mean, solved line


def test_plot_comparison_against_environment_steps():
    figure = plot_comparison([experiment("BMCSP-A"), experiment("OSPL-A")], x="env_steps")
    assert figure.axes[0].get_xlabel() == "environment steps"
    assert [line.get_label() for line in figure.axes[0].lines[:2]] == ["BMCSP-A", "OSPL-A"]
    with pytest.raises(ValueError, match="x must be"):
        plot_comparison([experiment()], x="time")


def test_plot_against_2019_draws_the_2019_runs_and_the_mean_against_epochs_and_steps():
    original = load_2019_all()["BMCSP-A"]
    figure = plot_against_2019(experiment(), original)
    by_epoch, by_steps = figure.axes[:2]
    assert (by_epoch.get_xlabel(), by_steps.get_xlabel()) == ("epoch", "environment steps")
    assert len(by_epoch.lines) == 5 + 1 + 1  # the 2019 runs, the mean, the solved line
    assert by_steps.lines[0].get_xdata().tolist() == original.runs[0].env_steps
    assert by_epoch.lines[5].get_label() == "acteach mean (3 seeds)"
    bands = {collection.get_label(): collection for collection in by_epoch.collections}
    assert set(bands) == {"80% of acteach runs", "95% interval"}


def test_run_band_is_the_runs_quantiles_epoch_by_epoch():
    matrix = np.array([[float(seed), 10.0 * seed] for seed in range(11)])
    low, high = run_band(matrix)
    assert low.tolist() == [1.0, 10.0] and high.tolist() == [9.0, 90.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an epoch no seed reached is NaN, silently
        assert np.isnan(run_band(np.array([[1.0, np.nan], [3.0, np.nan]]))[0][1])


def test_plot_five_seeds_marks_each_group_and_the_2019_and_essay_counts():
    ours = ExperimentResults(get_spec("BSHA-A"), [run_with([200] * 5 if seed % 4 else [9.4] * 5, seed=seed)
                                                  for seed in range(10)])
    figure = plot_five_seeds([ours], load_2019_all())
    axis = figure.axes[0]
    dots = np.concatenate([collection.get_offsets() for collection in axis.collections[:-2]])
    assert sorted(dots[:, 1].tolist()) == [3, 4]  # seeds 0-4 and 5-9
    assert [text.get_text() for text in axis.get_legend().get_texts()] == [
        "a group of 5 seeds", "2019 runs", "the essay"]


def test_plot_forest_draws_a_line_per_effect_and_fills_the_dots_a_test_shows():
    rows = ["A: one", "A: two", "B: one"]
    measures = {"success rate": [(0.1, -0.1, 0.3), (0.4, 0.2, 0.6), (-0.2, -0.4, 0.0)],
                "area": [(5.0, -2.0, 12.0), (30.0, 20.0, 40.0), (-1.0, -3.0, 1.0)]}
    shown = {"success rate": [False, True, False], "area": [False, True, True]}
    figure = plot_forest(rows, measures, shown=shown, legend=("shown", "not shown"))
    first, second = figure.axes
    heights = dict(zip((label.get_text() for label in first.get_yticklabels()), first.get_yticks()))
    assert sorted(heights, key=heights.get, reverse=True) == rows  # the first row on top
    assert not any(label.get_text() for label in second.get_yticklabels())
    filled, hollow = first.collections[1:]
    assert filled.get_offsets().tolist() == [[0.4, 1.0]]
    assert sorted(hollow.get_offsets()[:, 0].tolist()) == [-0.2, 0.1]
    assert second.collections[1].get_offsets().tolist() == [[30.0, 1.0], [-1.0, 0.0]]
    assert [text.get_text() for text in second.get_legend().get_texts()] == ["shown", "not shown"]


def test_plot_forest_in_a_grid_names_the_rows_beside_each_row_of_panels():
    import matplotlib.pyplot as plt
    rows = ["A: one", "B: one"]
    figure, grid = plt.subplots(2, 2)
    measures = {name: [(0.0, -1.0, 1.0), (1.0, 0.5, 1.5)] for name in ("a", "b", "c", "d")}
    plot_forest(rows, measures, axes=list(grid.flat))
    named = [bool([label.get_text() for label in axis.get_yticklabels() if label.get_text()])
             for axis in grid.flat]
    assert named == [True, False, True, False]
    plt.close(figure)


def test_plot_profiles_draws_a_panel_per_experiment_with_both_codes_runs():
    rows = [("BMCSP-A", np.linspace(20, 200, 30), np.array([150.0, 180, 195, 199, 200])),
            ("OSPL-A", np.full(30, 9.4), np.array([9.4, 12, 30, 40, 200]))]
    figure = plot_profiles(rows, np.linspace(0, 200, 101), columns=2)
    first, second = figure.axes
    assert (first.get_title(), second.get_title()) == ("BMCSP-A", "OSPL-A")
    assert [line.get_label() for line in first.get_lines()][:2] == ["the book's 30 runs", "5 2019 runs"]
    matplotlib.pyplot.close(figure)

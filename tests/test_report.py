import pytest

from acteach import runner
from acteach.original import load_2019_all
from acteach.report import (QUANTITIES, MissingRunsError, cached_report, cached_results, compare, group_successes,
                            report_text, seed_ranges)
from acteach.results import ExperimentResults
from acteach.runner import cache_run
from acteach.specs import SPECS, VARIANTS
from acteach.stats import fisher_exact, holm, mann_whitney
from tests.test_results import run_with

SOLVED = [100.0, 150.0, 200.0, 200.0, 200.0, 200.0, 200.0]
COLLAPSED = [20.0, 9.4, 9.4, 9.4, 9.4, 9.4, 9.4]
SLOW = [20.0, 60.0, 120.0, 150.0, 170.0, 180.0, 196.0]


def experiment(tag, curves):
    return ExperimentResults(SPECS[tag], [run_with(curve, seed=seed) for seed, curve in enumerate(curves)])


def pair():
    ours = experiment("BSHA-A", [SOLVED] * 6 + [COLLAPSED] * 3 + [SLOW])
    theirs = experiment("BSHA-A", [SOLVED] + [COLLAPSED] * 4)
    return ours, theirs


def test_each_quantity_with_its_test():
    rows = {row.quantity: row for row in compare([pair()])}
    assert list(rows) == [quantity.name for quantity in QUANTITIES]
    assert (rows["solved"].ours, rows["solved"].theirs) == ("6/10", "1/5")
    assert rows["solved"].p_value == fisher_exact(6, 10, 1, 5) and rows["solved"].test == "Fisher exact"
    assert (rows["reached 195"].ours, rows["collapsed"].ours, rows["collapsed"].theirs) == ("7/10", "3/10", "4/5")
    assert rows["solved"].effect == "+0.40 [-0.11, +0.68]"  # statsmodels: -0.1126, 0.6838
    # epochs to 195: 3, 3, ... (SOLVED reaches 200 in epoch 3), 7 (SLOW), never (the collapsed runs)
    assert rows["epochs to 195"].p_value == pytest.approx(
        mann_whitney([3] * 6 + [float("inf")] * 3 + [7], [3] + [float("inf")] * 4)[1])
    assert (rows["epochs to 195"].ours, rows["epochs to 195"].theirs) == ("median 3", "never")
    assert rows["epochs to 195"].effect == "P(sooner) 0.74"  # (6 * 4 + 6 / 2 + 4 + 12 / 2) / 50 pairs
    assert rows["area under curve"].test == "Mann-Whitney"
    assert rows["area under curve"].ours == f"{(6 * sum(SOLVED) + 3 * sum(COLLAPSED) + sum(SLOW)) / 70:.1f}"


def test_holm_adjusts_over_the_whole_table():
    pairs = [pair(), (experiment("OSHA-A", [SOLVED] * 30), experiment("OSHA-A", [COLLAPSED] * 5))]
    rows = compare(pairs)
    assert [row.adjusted_p for row in rows] == holm([row.p_value for row in rows])
    by_name = {(row.tag, row.quantity): row for row in rows}
    assert by_name["OSHA-A", "solved"].p_value == pytest.approx(1 / 324_632)  # 30/30 against 0/5
    assert by_name["OSHA-A", "solved"].verdict == "differs"
    assert by_name["BSHA-A", "solved"].verdict == "consistent"


def test_five_seed_groups_are_disjoint_and_in_seed_order():
    ours = experiment("BSHA-A", [SOLVED] * 5 + [COLLAPSED, SOLVED, COLLAPSED, COLLAPSED, SOLVED] + [SOLVED] * 3)
    assert group_successes(ours) == [5, 2]  # the last three seeds make no group of five
    assert group_successes(ours, size=2) == [2, 2, 1, 1, 1, 2]


def test_the_report_is_stable_plain_text():
    ours, theirs = pair()
    text = report_text([ours], {"BSHA-A": theirs})
    assert text == report_text([ours], {"BSHA-A": theirs})
    lines = text.splitlines()
    assert lines[:3] == [
        "experiment  quantity           acteach   2019  acteach - 2019 [95%]  test              p  Holm p  verdict",
        "BSHA-A      solved                6/10    1/5  +0.40 [-0.11, +0.68]  Fisher exact  0.282   0.601  consistent",
        "            reached 195           7/10    1/5  +0.50 [-0.02, +0.75]  Fisher exact  0.119   0.594  consistent",
    ]
    assert lines[4] == ("            epochs to 195     median 3  never  P(sooner) 0.74        Mann-Whitney  0.200"
                        "   0.601  consistent")
    prose = " ".join(lines)
    assert "acteach: 10 seeds (0-9); 2019: the 5 logged runs" in prose
    assert "Holm-Bonferroni over the table's 5 tests (1 experiment x 5 quantities)" in prose
    assert lines[-2:] == [
        "experiment  solved per group of 5 seeds  fewest-most  all seeds  essay  2019  groups as 2019",
        "BSHA-A      5 1                          1-5               6/10    1/5   1/5  1 of 2",
    ]


def test_seed_ranges():
    assert seed_ranges([0, 1, 2, 3, 4]) == "0-4"
    assert seed_ranges([0, 1, 2, 5, 7, 8]) == "0-2 5 7-8"


def test_cached_results_train_nothing_and_name_what_is_missing(cache, monkeypatch):
    monkeypatch.setattr(runner, "_train_all", lambda *args: pytest.fail("the report must not train"))
    spec = SPECS["BSHA-A"]
    for seed in (0, 1, 3):
        cache_run(spec, run_with(SOLVED, seed=seed))
    with pytest.raises(MissingRunsError) as error:
        cached_results([spec, SPECS["OSHA-A"]], [0, 1, 2, 3, 4])
    assert str(error.value) == ("7 runs are not in the cache (BSHA-A seeds 2 4; OSHA-A seeds 0-4); train them with: "
                                "python -m acteach run BSHA-A OSHA-A --seeds 0 1 2 3 4")
    with pytest.raises(MissingRunsError, match=r"237 runs .*; BSHA-A seeds 2 4-29; .* with: python -m acteach run$"):
        cached_results(list(SPECS.values()), runner.BOOK_SEEDS)
    with pytest.raises(MissingRunsError, match=r"^1 run is not in the cache \(BSHA-A seed 2\); train it with: "
                                               r"python -m acteach run BSHA-A --seeds 0 1 2 3$"):
        cached_results([spec], [0, 1, 2, 3])
    found = cached_results([spec], [0, 1, 3])
    assert found["BSHA-A"].seeds == [0, 1, 3]


def test_cached_report_against_the_2019_runs(cache):
    spec = SPECS["OSHA-A"]
    for seed in range(5):
        cache_run(spec, run_with(SOLVED if seed % 2 else COLLAPSED, seed=seed))
    text = cached_report([spec], range(5))
    assert text == report_text([cached_results([spec], range(5))["OSHA-A"]], load_2019_all())
    assert text.splitlines()[1].split()[:4] == ["OSHA-A", "solved", "2/5", "2/5"]
    with pytest.raises(ValueError, match="no 2019 runs of OSTWO-H-SL; the 2019 runs are of: BMCSP-A"):
        cached_report([VARIANTS["OSTWO-H-SL"]], range(5))

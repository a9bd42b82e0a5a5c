import pytest

from acteach import runner
from acteach.cache import cache_run
from acteach.errors import UnknownExperimentError
from acteach.original import load_2019_all
from acteach.report import MissingRunsError, cached_report, cached_results, group_successes, report_text, seed_ranges
from acteach.experiments import SPECS, VARIANTS
from tests.fakes import COLLAPSED, SOLVED, experiment, pair, run_with


def test_five_seed_groups_are_disjoint_and_in_seed_order():
    ours = experiment("BSHA-A", [SOLVED] * 5 + [COLLAPSED, SOLVED, COLLAPSED, COLLAPSED, SOLVED] + [SOLVED] * 3)
    assert group_successes(ours) == [5, 2]  # the last three seeds make no group of five
    assert group_successes(ours, size=2) == [2, 2, 1, 1, 1, 2]


def test_the_report_is_stable_plain_text():
    ours, theirs = pair()
    text = report_text([ours], {"BSHA-A": theirs})
    assert text == report_text([ours], {"BSHA-A": theirs})
    lines = text.splitlines()
    assert lines[:4] == [
        "  quantity           acteach   2019  difference [95%]           p  Holm p  verdict",
        "BSHA-A",
        "  final return *       200.0    9.4  +153.8 [+0.0, +190.6]  0.200   0.200  inconclusive",
        "  solved                6/10    1/5  +0.40 [-0.11, +0.68]   0.282   0.601  inconclusive",
    ]
    assert lines[6] == "  epochs to 195     median 3  never  P(sooner) 0.74         0.200   0.601  inconclusive"
    assert max(map(len, lines)) <= 96  # the book's column
    prose = " ".join(lines)
    assert "acteach: 10 seeds (0-9); 2019: the 5 logged runs" in prose
    assert "Holm-Bonferroni within two families: the primary test, the 5 other tests." in prose
    assert "0 reproduced, 0 not reproduced, 1 inconclusive." in prose
    assert "BSHA-A      +153.8 [+0.0, +190.6]              0.06  -        0 / 0     inconclusive" in lines
    assert "Pooled" not in prose  # one experiment: nothing to pool
    assert "0.2 against 0.8 with probability 0.49 at 0.05 and 0.27 at 0.05 / 5;" in prose
    assert "no outcome of 10 and 5 runs could show a margin narrower than 0.35." in prose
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
    assert text.splitlines()[1] == "OSHA-A"
    assert text.splitlines()[3].split()[:4] == ["solved", "2/5", "2/5", "+0.00"]
    with pytest.raises(UnknownExperimentError, match="no 2019 runs of OSTWO-H-SL; the 2019 runs are of: BMCSP-A"):
        cached_report([VARIANTS["OSTWO-H-SL"]], range(5))

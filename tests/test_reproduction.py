import pytest

from acteach.evidence import shift_equivalence
from acteach.reproduction import DIVERGED_SCORE, QUANTITIES, compare, pooled, verdicts
from acteach.stats import fisher_exact, hodges_lehmann, holm, mann_whitney
from tests.fakes import COLLAPSED, SLOW, SOLVED, experiment, pair, run_with


def test_each_quantity_with_its_test():
    rows = {row.quantity: row for row in compare([pair()])}
    assert list(rows) == [quantity.name for quantity in QUANTITIES]
    assert [name for name, row in rows.items() if row.primary] == ["final return"]
    assert (rows["solved"].ours, rows["solved"].theirs) == ("6/10", "1/5")
    assert rows["solved"].p_value == fisher_exact(6, 10, 1, 5) and rows["solved"].test == "Fisher exact"
    assert (rows["reached 195"].ours, rows["collapsed"].ours, rows["collapsed"].theirs) == ("7/10", "3/10", "4/5")
    assert rows["solved"].effect == "+0.40 [-0.11, +0.68]"  # statsmodels: -0.1126, 0.6838
    # epochs to 195: 3, 3, ... (SOLVED reaches 200 in epoch 3), 7 (SLOW), never (the collapsed runs)
    assert rows["epochs to 195"].p_value == pytest.approx(
        mann_whitney([3] * 6 + [float("inf")] * 3 + [7], [3] + [float("inf")] * 4)[1])
    assert (rows["epochs to 195"].ours, rows["epochs to 195"].theirs) == ("median 3", "never")
    assert rows["epochs to 195"].effect == "P(sooner) 0.74"  # (6 * 4 + 6 / 2 + 4 + 12 / 2) / 50 pairs
    finals = [sum(curve[-5:]) / 5 for curve in [SOLVED] * 6 + [COLLAPSED] * 3 + [SLOW]]
    old = [sum(curve[-5:]) / 5 for curve in [SOLVED] + [COLLAPSED] * 4]
    shift, low, high = hodges_lehmann(finals, old)
    assert rows["final return"].effect == f"{shift:+.1f} [{low:+.1f}, {high:+.1f}]"
    assert rows["final return"].equivalence == shift_equivalence(finals, old, 10.0)
    assert rows["area under curve"].test == "Mann-Whitney" and rows["area under curve"].equivalence is None
    assert rows["solved"].equivalence.margin == 0.2


def test_holm_adjusts_within_the_primary_and_the_secondary_family():
    pairs = [pair(), (experiment("OSHA-A", [SOLVED] * 30), experiment("OSHA-A", [COLLAPSED] * 5))]
    rows = compare(pairs)
    for primary in (True, False):
        family = [row for row in rows if row.primary == primary]
        assert [row.adjusted_p for row in family] == holm([row.p_value for row in family])
    assert sum(row.primary for row in rows) == 2
    by_name = {(row.tag, row.quantity): row for row in rows}
    assert by_name["OSHA-A", "solved"].p_value == pytest.approx(1 / 324_632)  # 30/30 against 0/5
    assert by_name["OSHA-A", "solved"].verdict == "differs"
    assert by_name["BSHA-A", "solved"].verdict == "inconclusive"


def test_verdicts_reproduced_not_reproduced_inconclusive():
    same = (experiment("BMCSP-A", [SOLVED] * 30), experiment("BMCSP-A", [SOLVED] * 5))
    apart = (experiment("OSHA-A", [SOLVED] * 30), experiment("OSHA-A", [COLLAPSED] * 5))
    found = {verdict.tag: verdict for verdict in verdicts([same, apart, pair()])}
    assert found["BMCSP-A"].word == "reproduced" and found["BMCSP-A"].equivalence_power == 1.0
    assert found["OSHA-A"].word == "not reproduced"
    assert "final return" in found["OSHA-A"].differing and "solved" in found["OSHA-A"].differing
    assert found["BSHA-A"].word == "inconclusive" and found["BSHA-A"].differing == ()


def test_a_diverged_run_counts_against_it():
    diverged = run_with(SOLVED, seed=1, diverged_at=7)
    ours = experiment("BMCSP-A", [SOLVED] * 3)
    ours.runs.append(diverged)
    measure = {quantity.name: quantity.measure for quantity in QUANTITIES}
    assert measure["final return"](diverged) == measure["area under curve"](diverged) == DIVERGED_SCORE
    assert measure["final return"](ours.runs[0]) == 200.0
    (verdict,) = verdicts([(ours, experiment("BMCSP-A", [SOLVED] * 5))])
    assert verdict.diverged == (1, 0)


def test_pooled_tests_compare_each_experiment_within_itself():
    pairs = [pair(), (experiment("OSHA-A", [SOLVED] * 30), experiment("OSHA-A", [COLLAPSED] * 5))]
    result = pooled(pairs)
    assert result.odds_ratio > 1 and result.rate_p < 0.01 and result.return_z > 0
    flipped = pooled([(second, first) for first, second in pairs])
    assert flipped.return_z == pytest.approx(-result.return_z) and flipped.rate_p == pytest.approx(result.rate_p)

"""The pinned-environment report and the comparison of runs with the book's result hashes."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from acteach import provenance, run
from acteach.report import seed_ranges
from acteach.results import ExperimentResults
from acteach.experiments import get_spec

REPO = Path(__file__).resolve().parents[1]


@dataclass
class FakeRun:
    tag: str
    spec_key: str
    seed: int
    digest: str

    def result_hash(self) -> str:
        return self.digest


RECORD = {"runs": {"k1": {"tag": "A", "hashes": {"0": "h0", "1": "h1", "2": "h2"}}}}


def test_the_shipped_hashes_record_the_locked_versions():
    """The environment recorded beside the hashes is the one constraints.txt pins (else: record them again)."""
    pins = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", (REPO / "constraints.txt").read_text(), re.M))
    book = provenance.book_record()["environment"]
    assert book["python"] == "3.11"
    assert book["machine"] == "x86_64"
    for name in ("torch", "numpy", "gymnasium"):
        assert book[name].split("+")[0] == pins[name], f"{name}: hashes recorded with {book[name]}, lock {pins[name]}"


def test_the_test_environment_is_the_pinned_one_and_says_so_in_fixed_words():
    assert provenance.environment_differences() == {}
    text = provenance.environment_report()
    assert text.startswith("This is the pinned environment")
    book = provenance.book_record()["environment"]
    assert all(value in text for value in book.values())
    assert "Xeon" not in text and "EPYC" not in text  # nothing that names this machine


def test_a_different_environment_lists_what_differs():
    here = dict(provenance.book_record()["environment"], python="3.13", numpy="9.9.9")
    assert set(provenance.environment_differences(here)) == {"python", "numpy"}
    text = provenance.environment_report(here)
    assert text.startswith("This is not the pinned environment")
    differing = [line for line in text.splitlines() if line.endswith("<- differs")]
    assert len(differing) == 2 and "3.13" in differing[0] and "9.9.9" in differing[1]


def test_comparison_sorts_runs_into_matching_differing_and_unrecorded():
    runs = [FakeRun("A", "k1", 0, "h0"), FakeRun("A", "k1", 1, "other"), FakeRun("A", "k1", 2, "h2"),
            FakeRun("B", "k2", 0, "x")]
    comparison = provenance.compare_hashes({"A": runs[:3], "B": [runs[3]]}, RECORD)
    assert [run.seed for run in comparison.matching] == [0, 2]
    assert comparison.differing == [runs[1]]
    assert comparison.unrecorded == [runs[3]]
    text = comparison.text()
    assert "1 of 4 runs differ from the book's:\n  A: seeds 1\n" in text
    assert "2 of 4 runs give the book's results bit for bit." in text
    assert "1 of 4 runs have no recorded hash (the book did not record them):\n  B: seeds 0" in text


def test_all_matching_runs_give_one_line():
    runs = [FakeRun("A", "k1", seed, f"h{seed}") for seed in range(3)]
    assert provenance.compare_hashes(runs, RECORD).text() == (
        "3 runs of 1 experiment: all give the book's results bit for bit (their result hashes are the book's).")


def test_seed_lists_are_compressed_to_ranges():
    assert seed_ranges([4, 0, 1, 2, 7, 9, 8], separator=", ") == "0-2, 4, 7-9"


def test_compare_rejects_what_holds_no_runs():
    with pytest.raises(TypeError, match="compare_with_book takes runs"):
        provenance.compare_hashes(42, RECORD)


def test_a_quick_run_here_gives_the_shipped_hash(cache, capsys):
    """End to end: one run of the check set, trained here, matches the hash the book recorded for it."""
    spec = get_spec("BMCSP-A", quick=True)
    assert spec.key() in provenance.book_record()["runs"], "the check set is not stored: scripts/record_results.py"
    results = run(spec, [0], workers=1, progress=False)
    assert isinstance(results, ExperimentResults)
    provenance.compare_with_book(results)
    assert capsys.readouterr().out == ("1 run of 1 experiment: all give the book's results bit for bit "
                                       "(their result hashes are the book's).\n")

"""The book's stored results are what this code computes, bit for bit.

The notebooks under nbval replay their runs from ``acteach/data`` (conftest.py), so every number they print comes
from the stored runs. This module is what ties those runs to the code: it checks that the store is whole, and it
retrains, from scratch and in full, the first stored seed of every spec a notebook shows (every experiment, variant
and sweep point, in full and in class mode), plus the quick check set of ``scripts/check_hashes.py``, and
requires each run's result hash to be the stored one. A change to the training code that changes any number
changes the bits of every run it touches, so one seed per spec catches it; the main job (``scripts/reproduce.sh``)
retrains every stored run.
"""

from __future__ import annotations

import os

import pytest

from acteach import environment, runner, store

INDEX = store.index()


def test_the_stored_results_are_stamped_with_this_training_code():
    assert INDEX["code_version"] == runner.code_version(), (
        "the training code changed since the results were stored, so the notebooks would train instead of "
        "replaying: scripts/record_results.py --restamp if the numbers stay the same, else record them again")


def test_every_stored_file_is_whole_and_holds_the_indexed_runs():
    for key, stored in store.stored_files().items():
        entry = INDEX["runs"][key]
        assert stored.spec.key() == key and stored.spec.tag == entry["tag"]
        assert {str(seed): run.result_hash() for seed, run in stored.runs.items()} == entry["hashes"]
        assert all(run.spec_key == key and run.seed == seed for seed, run in stored.runs.items())


def test_the_check_set_is_stored():
    for spec in environment.check_specs():
        stored = INDEX["runs"].get(spec.key(), {}).get("hashes", {})
        assert set(map(str, environment.CHECK_SEEDS)) <= set(stored), f"{spec.tag}: check seeds not stored"


@pytest.mark.slow
def test_retrained_runs_are_the_stored_runs_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setenv("ACTEACH_CACHE", str(tmp_path))
    differing, retrained = [], 0
    check = {spec.key() for spec in environment.check_specs()}
    for seed, specs in store.retraining_sample(check, environment.CHECK_SEEDS):
        results = runner.run_many(specs, [seed], use_cache=False, workers=os.cpu_count(), progress=False)
        for spec in specs:
            retrained += 1
            if results[spec.tag].runs[0].result_hash() != INDEX["runs"][spec.key()]["hashes"][str(seed)]:
                differing.append(f"{spec.tag} seed {seed}")
    print(f"\n{retrained} stored runs retrained, {len(differing)} differ")
    assert not differing, (f"{len(differing)} of {retrained} retrained runs differ from the stored ones "
                           f"({', '.join(differing[:10])}): the training code computes other numbers than the book "
                           "shows; if that is meant, record the results again (scripts/record_results.py)")

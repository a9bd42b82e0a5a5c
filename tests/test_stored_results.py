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
from acteach.specs import ExperimentSpec

INDEX = store.index()


def test_the_stored_results_are_stamped_with_this_training_code():
    assert INDEX["code_version"] == runner.code_version(), (
        "the training code changed since the results were stored, so the notebooks would train instead of "
        "replaying: record them again (scripts/record_results.py)")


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


def retrained_sample() -> list[tuple[int, list[ExperimentSpec]]]:
    """The runs retrained, as (seed, specs) groups that train together, with distinct tags in each (a quick
    version has its experiment's tag): each spec's first stored seed, and every seed of the check set."""
    check = {spec.key() for spec in environment.check_specs()}
    groups: list[tuple[int, list[ExperimentSpec]]] = []
    for key, stored in store.stored_files().items():
        seeds = sorted(stored.runs)
        for seed in sorted(set(environment.CHECK_SEEDS) & set(seeds)) if key in check else seeds[:1]:
            group = next((specs for group_seed, specs in groups if group_seed == seed
                          and stored.spec.tag not in {spec.tag for spec in specs}), None)
            if group is None:
                groups.append((seed, group := []))
            group.append(stored.spec)
    return groups


@pytest.mark.slow
def test_retrained_runs_are_the_stored_runs_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setenv("ACTEACH_CACHE", str(tmp_path))
    differing, retrained = [], 0
    for seed, specs in retrained_sample():
        results = runner.run_many(specs, [seed], use_cache=False, workers=os.cpu_count(), progress=False)
        for spec in specs:
            retrained += 1
            if results[spec.tag].runs[0].result_hash() != INDEX["runs"][spec.key()]["hashes"][str(seed)]:
                differing.append(f"{spec.tag} seed {seed}")
    print(f"\n{retrained} stored runs retrained, {len(differing)} differ")
    assert not differing, (f"{len(differing)} of {retrained} retrained runs differ from the stored ones "
                           f"({', '.join(differing[:10])}): the training code computes other numbers than the book "
                           "shows; if that is meant, record the results again (scripts/record_results.py)")

"""The book's stored results are what this code computes, bit for bit.

The notebooks under nbval replay their runs from ``acteach/data`` (conftest.py), so every number they print comes
from the stored runs. This module is what ties those runs to the code: it checks that the store is whole, and it
retrains from scratch a sample of the stored runs (:func:`acteach.store.retraining_sample`) and requires each
run's result hash to be the stored one: every stored spec in class mode, the check set of
``scripts/check_hashes.py``, and in full the book's eight experiments and enough other specs that every setting
a stored spec uses (network, target, batch size, each quirk's value) runs to its last epoch. A change to the
training code that changes any number changes the bits of every run it touches, so this catches it; the main job
(``scripts/reproduce.sh``) retrains every stored run.
"""

from __future__ import annotations

import pytest

from acteach import provenance, runner, store
from acteach.cache import code_version
from acteach.experiments import SPECS

INDEX = store.index()


def test_the_stored_results_are_stamped_with_this_training_code():
    assert INDEX["code_version"] == code_version(), (
        "the training code changed since the results were stored, so the notebooks would train instead of "
        "replaying: scripts/record_results.py --restamp if the numbers stay the same, else record them again")


def test_every_stored_file_is_whole_and_holds_the_indexed_runs():
    for key, stored in store.stored_files().items():
        entry = INDEX["runs"][key]
        assert stored.spec.key() == key and stored.spec.tag == entry["tag"]
        assert {str(seed): run.result_hash() for seed, run in stored.runs.items()} == entry["hashes"]
        assert all(run.spec_key == key and run.seed == seed for seed, run in stored.runs.items())


def test_the_check_set_is_stored():
    for spec in provenance.check_specs():
        stored = INDEX["runs"].get(spec.key(), {}).get("hashes", {})
        assert set(map(str, provenance.CHECK_SEEDS)) <= set(stored), f"{spec.tag}: check seeds not stored"


def test_the_sample_retrains_every_experiment_in_full_and_every_stored_spec():
    sample = provenance.retraining_sample()
    retrained = {spec.key() for spec, _ in sample}
    in_full = [spec for spec, _ in sample if spec != spec.quick()]
    assert {spec.key() for spec in SPECS.values()} <= {spec.key() for spec in in_full}
    for key, stored in store.stored_files().items():
        assert key in retrained or stored.spec.quick().key() in retrained, f"{stored.spec.tag} is not retrained"
    stored_full = [stored.spec for stored in store.stored_files().values() if stored.spec != stored.spec.quick()]
    assert set().union(*map(store.code_settings, stored_full)) <= set().union(*map(store.code_settings, in_full))


@pytest.mark.slow
def test_retrained_runs_are_the_stored_runs_bit_for_bit():
    runs = runner.retrain(provenance.retraining_sample(), progress=False)
    differing = [f"{spec.tag} seed {run.seed}" for spec, run in runs
                 if run.result_hash() != INDEX["runs"][spec.key()]["hashes"][str(run.seed)]]
    print(f"\n{len(runs)} stored runs retrained, {len(differing)} differ")
    assert not differing, (f"{len(differing)} of {len(runs)} retrained runs differ from the stored ones "
                           f"({', '.join(differing[:10])}): the training code computes other numbers than the book "
                           "shows; if that is meant, record the results again (scripts/record_results.py)")

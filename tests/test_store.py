"""The stored results as a mechanism: packing, checksums, replay, and what a damaged store says."""

from __future__ import annotations

import gzip
import hashlib
import json

import pytest

from acteach import provenance, run, settings, store
from acteach.cache import code_version, load_cached, training_code
from acteach.record import RunResult
from acteach.experiments import get_spec

SPEC = get_spec("OSPL-A", quick=True)


def fake_run(seed: int, value: float = 100.0) -> RunResult:
    return RunResult(tag=SPEC.tag, spec_key=SPEC.key(), seed=seed, average_return=[value, value + 0.1],
                     actor_loss=[0.1, 1 / 3], critic_loss=[2.0, 1e-30], env_steps=[10, 20],
                     episode_returns=[9.0, 11.0], diverged_at=None, parameter_hash="ab" * 32, wall_seconds=1.5)


@pytest.fixture
def shipped(tmp_path, monkeypatch):
    """A store of two runs of SPEC in a folder of its own, written as the record script writes it."""
    monkeypatch.setattr(store, "data_dir", lambda: tmp_path)
    store.index.cache_clear()
    store.load_file.cache_clear()
    record = store.write(tmp_path, {SPEC: [fake_run(1), fake_run(0)]},
                         {"environment": {}, "code_version": code_version(),
                          "training_code": training_code()})
    yield tmp_path, record
    store.index.cache_clear()
    store.load_file.cache_clear()


def test_a_stored_run_comes_back_bit_for_bit_marked_as_replayed(shipped):
    _, record = shipped
    run_back = store.stored_run(SPEC, 0, training_code())
    assert run_back.replayed and run_back.result_hash() == fake_run(0).result_hash()
    assert run_back.actor_loss[1] == 1 / 3 and run_back.critic_loss[1] == 1e-30
    assert record["runs"][SPEC.key()]["hashes"] == {"0": fake_run(0).result_hash(), "1": fake_run(1).result_hash()}
    assert "replayed" not in run_back.to_dict()


def test_packing_the_same_runs_gives_the_same_bytes():
    assert store.pack(SPEC, [fake_run(0), fake_run(1)]) == store.pack(SPEC, [fake_run(1), fake_run(0)])


def test_nothing_is_replayed_for_other_training_code_another_seed_or_an_unstored_spec(shipped):
    assert store.stored_run(SPEC, 0, "other code") is None
    assert store.stored_run(SPEC, 7, training_code()) is None
    assert store.stored_run(get_spec("OSPL-A"), 0, training_code()) is None


def test_the_runner_replays_only_when_asked(shipped, cache, monkeypatch):
    monkeypatch.setenv(settings.REPLAY, "1")
    replayed = run(SPEC, [0, 1], progress=False)
    assert all(each.replayed for each in replayed.runs)
    assert not list(cache.glob("**/*.json")), "a replayed run is not cached as if trained here"
    assert provenance.compare_hashes(replayed).text() == (
        "2 runs of 1 experiment: replayed from the book's stored results (ACTEACH_REPLAY=1), not trained here;\n"
        "ACTEACH_REPLAY=0 trains them and compares them with the book's.")


@pytest.mark.parametrize("damage, message", [
    (lambda path: path.write_bytes(path.read_bytes()[:40]), "does not match its checksum"),
    (lambda path: path.write_bytes(path.read_bytes() + b"x"), "does not match its checksum"),
    (lambda path: path.unlink(), "is missing"),
])
def test_a_damaged_stored_file_is_a_one_line_error_naming_it_and_the_fix(shipped, damage, message):
    folder, _ = shipped
    path = folder / store.RESULTS_FOLDER / f"{SPEC.key()}.json.gz"
    damage(path)
    with pytest.raises(store.StoreError) as raised:
        store.stored_run(SPEC, 0, training_code())
    text = str(raised.value)
    assert str(path) in text and message in text and "scripts/record_results.py" in text and "\n" not in text


def test_a_damaged_index_is_a_one_line_error(shipped):
    folder, _ = shipped
    (folder / store.INDEX_FILE).write_text('{"format": "acteach-book-hashes/2", "runs": {', encoding="utf-8")
    store.index.cache_clear()
    with pytest.raises(store.StoreError, match=r"book_hashes.json is not valid JSON .*record_results.py$"):
        store.index()


def test_a_damaged_store_loses_no_run_already_trained(shipped, cache, monkeypatch):
    folder, _ = shipped
    monkeypatch.setenv(settings.REPLAY, "1")
    other = get_spec("BMCSP-A", quick=True)
    run(other, [0], progress=False)  # trained and cached
    (folder / store.RESULTS_FOLDER / f"{SPEC.key()}.json.gz").write_bytes(b"")
    with pytest.raises(store.StoreError):
        run(SPEC, [0], progress=False)
    assert load_cached(other, 0) is not None


def test_the_checksum_is_of_the_compressed_bytes(shipped):
    folder, record = shipped
    packed = (folder / store.RESULTS_FOLDER / f"{SPEC.key()}.json.gz").read_bytes()
    assert record["runs"][SPEC.key()]["sha256"] == hashlib.sha256(packed).hexdigest()
    assert json.loads(gzip.decompress(packed))["format"] == store.RESULTS_FORMAT


def test_adding_runs_keeps_every_stored_run_and_adds_the_cached_ones(shipped):
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import record_results

    other = get_spec("BSHA-A", quick=True)
    cached = {SPEC.key(): (SPEC, [fake_run(0, value=5.0), fake_run(2)]),
              other.key(): (other, [fake_run(3)])}
    merged = record_results.with_stored_runs(cached)
    spec, runs = merged[SPEC.key()]
    assert spec == SPEC and [run.seed for run in runs] == [0, 1, 2]
    assert runs[0].average_return[0] == 100.0  # the stored seed 0 is kept, not the cached one
    assert [run.seed for run in merged[other.key()][1]] == [3]

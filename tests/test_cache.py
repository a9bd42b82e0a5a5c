import json

import pytest

from acteach.cache import cache_path, cache_run, code_version, computed_code, load_cached, training_modules
from acteach.runner import run
from acteach.experiments import get_spec
from tests.fakes import fake_result

QUICK = get_spec("OSPL-A").replace(max_epoch=2, stage_size=5)


def test_finished_runs_are_cached_and_reused(cache):
    first = run(QUICK, seeds=[0, 1], workers=1)
    files = sorted(cache.rglob("*.json"))
    assert len(files) == 2 and all(path.parent.name == "OSPL-A" for path in files)
    record = json.loads(files[0].read_text())
    assert record["format"] == "acteach-run/1" and record["spec"]["tag"] == "OSPL-A"
    cache_run(QUICK, fake_result(QUICK, 1))  # a planted result proves the second call reads the cache
    second = run(QUICK, seeds=[0, 1])
    assert second.runs[0].result_hash() == first.runs[0].result_hash()
    assert second.runs[1].parameter_hash == "fake"
    assert not list(cache.rglob("*.tmp"))


def test_the_cache_key_is_spec_seed_and_code(cache):
    path = cache_path(QUICK, 3)
    assert path.name == f"{QUICK.key()}-seed3-{code_version()}.json"
    assert cache_path(QUICK.replace(gamma=0.5), 3) != path
    assert cache_path(QUICK.replace(note="prose"), 3) == path


def test_corrupted_cache_file_is_reported_and_recomputed(cache):
    cache_run(QUICK, fake_result(QUICK, 0))
    path = cache_path(QUICK, 0)
    record = json.loads(path.read_text())
    record["result"]["average_return"] = [1.0]
    path.write_text(json.dumps(record))
    with pytest.warns(RuntimeWarning, match="is corrupted .*checksum.*recomputing OSPL-A seed 0"):
        assert load_cached(QUICK, 0) is None
    path.write_text("{not json")
    with pytest.warns(RuntimeWarning, match="corrupted"):
        result = run(QUICK, seeds=[0]).runs[0]
    assert result.parameter_hash != "fake" and load_cached(QUICK, 0) == result


def test_the_code_version_reads_what_the_code_computes_not_what_it_says():
    source = b'"""A module."""\nX = 1  # a comment\n\ndef f(a):\n    """Doc."""\n    return a + X\n'
    reworded = b'"""Another docstring."""\n\nX = 1\n\n\ndef f(a):\n    """Other words."""  \n    return a + X\n'
    changed = b'"""A module."""\nX = 2\n\ndef f(a):\n    """Doc."""\n    return a + X\n'
    assert computed_code(source) == computed_code(reworded)
    assert computed_code(source) != computed_code(changed)
    only_a_docstring = computed_code(b'def f():\n    """Nothing else."""\n')
    assert "Pass" in only_a_docstring


def test_the_training_modules_are_the_engine_and_what_it_imports():
    assert training_modules() == {"algorithms", "collection", "cpu", "envs", "errors", "lanes", "matmul", "networks",
                                  "record", "returns", "rules", "specs"}
    assert "experiments" not in training_modules()  # the experiments' prose can be reworded without retraining


def test_without_the_cache_runs_train_again_and_replace_the_cached_ones(cache):
    cache_run(QUICK, fake_result(QUICK, 0))
    trained = run(QUICK, seeds=[0], use_cache=False, workers=1).runs[0]
    assert trained.parameter_hash != "fake" and load_cached(QUICK, 0) == trained


def test_a_cache_that_cannot_be_written_costs_the_reuse_not_the_run(cache):
    cache.mkdir()
    (cache / "OSPL-A").write_text("a file where the tag's folder would be")
    with pytest.warns(RuntimeWarning, match="OSPL-A seed 0 is not cached"):
        result = run(QUICK, seeds=[0], workers=1).runs[0]
    assert result.epochs == QUICK.max_epoch

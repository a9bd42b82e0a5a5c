import subprocess
import sys

import pytest

from acteach.cache import cache_run, load_cached
from acteach.cli import main
from acteach.experiments import SPECS, get_spec
from tests.fakes import fake_result


def test_list_shows_every_experiment(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for tag in SPECS:
        assert tag in out
    assert "OSTWO-H-SL" in out and "4000" in out and "leaky_relu" in out


def test_unknown_tag_is_a_one_line_error_with_status_2():
    done = subprocess.run([sys.executable, "-m", "acteach", "run", "BMCSP-A", "NOPE"], capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("acteach: error: unknown experiment tag 'NOPE'; valid tags: BMCSP-A, BMCSPN-NoD-A")


@pytest.mark.parametrize("command", [[], ["list"], ["run"], ["plot"], ["report"]])
def test_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert "usage: acteach" in capsys.readouterr().out


def test_bad_option_values_exit_2(capsys):
    for argv in (["run", "--seeds", "-1"], ["run", "--workers", "0"], ["plot"]):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["run", "--seeds", "0", "0"], "acteach run: error: seeds must be distinct, got 0 more than once"),
    (["report", "--seeds", "x"],
     "acteach report: error: argument --seeds: a seed must be a non-negative integer, got 'x'"),
    (["run", "--workers", "two"], "acteach run: error: argument --workers: must be a positive integer, got 'two'"),
])
def test_bad_seeds_and_workers_are_one_line_errors_naming_the_option(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == message


def test_damaged_stored_results_are_a_one_line_error_not_a_traceback(cache, capsys, monkeypatch):
    from acteach import store

    def damaged(*args):
        raise store.StoreError("acteach/data/results/x.json.gz: truncated; "
                               "regenerate it with scripts/record_results.py")

    monkeypatch.setenv("ACTEACH_REPLAY", "1")
    monkeypatch.setattr(store, "stored_run", damaged)
    assert main(["run", "BMCSP-A", "--seeds", "0"]) == 2
    assert capsys.readouterr().err == ("acteach: error: acteach/data/results/x.json.gz: "
                                       "truncated; regenerate it with scripts/record_results.py\n")


def test_run_prints_summaries_from_the_cache(cache, capsys):
    spec = get_spec("BMCSPL-A")  # a 2019 alias
    for seed in (0, 1):
        cache_run(spec, fake_result(spec, seed, value=199.0 if seed else 20.0))
    assert main(["run", "BMCSPL-A", "--seeds", "0", "1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("BMCSP-A: 1/2 runs solved")


def test_plot_writes_an_image(cache, tmp_path, capsys):
    for tag in ("BMCSP-A", "OSPL-A"):
        spec = get_spec(tag)
        for seed in (0, 1):
            cache_run(spec, fake_result(spec, seed))
    one, two = tmp_path / "one.png", tmp_path / "two.png"
    assert main(["plot", "BMCSP-A", "--seeds", "0", "1", "-o", str(one)]) == 0
    assert main(["plot", "BMCSP-A", "OSPL-A", "--seeds", "0", "1", "-o", str(two)]) == 0
    assert one.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and two.stat().st_size > 1000
    assert f"wrote {two}" in capsys.readouterr().out


def test_report_before_the_runs_exist_names_them_and_exits_2(cache):
    done = subprocess.run([sys.executable, "-m", "acteach", "report", "BSHA-A", "--seeds", "0", "1"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == ["acteach: error: 2 runs are not in the cache (BSHA-A seeds 0-1); train them "
                                        "with: python -m acteach run BSHA-A --seeds 0 1"]
    assert not cache.exists()  # nothing was trained


def test_report_with_replay_reads_the_stored_runs_the_cache_lacks(cache, capsys):
    assert main(["report", "BSHA-A", "--replay", "--seeds", "0", "1", "2", "3", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "BSHA-A" and lines[3].split()[0] == "solved"
    assert not cache.exists()  # nothing was trained, nothing cached


def test_report_prints_the_table_from_the_cache(cache, capsys):
    spec = get_spec("BSHA-A")
    for seed in range(5):
        cache_run(spec, fake_result(spec, seed, value=199.0 if seed else 9.4))
    assert main(["report", "BSHA-A", "--seeds", "0", "1", "2", "3", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "BSHA-A" and lines[2].split()[:4] == ["final", "return", "*", "199.0"]
    assert lines[3].split()[:3] == ["solved", "4/5", "1/5"]
    assert main(["report", "OSTWO-H-SL", "--seeds", "0"]) == 2
    assert capsys.readouterr().err.startswith("acteach: error: no 2019 runs of OSTWO-H-SL")


def test_quick_mode_trains_the_quick_versions(cache, monkeypatch, capsys):
    monkeypatch.setenv("ACTEACH_QUICK", "1")
    assert main(["run", "BSHA-A", "--seeds", "0", "--workers", "1"]) == 0
    spec = get_spec("BSHA-A")
    assert load_cached(spec.quick(), 0).epochs == spec.quick().max_epoch and load_cached(spec, 0) is None
    assert capsys.readouterr().out.startswith("BSHA-A: 0/1 runs solved")

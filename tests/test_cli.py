import subprocess
import sys

import pytest

from acteach.cli import main
from acteach.runner import store
from acteach.specs import SPECS, get_spec
from tests.test_runner import fake_result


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


@pytest.mark.parametrize("command", [[], ["list"], ["run"], ["plot"]])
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


def test_run_prints_summaries_from_the_cache(cache, capsys):
    spec = get_spec("BMCSPL-A")  # a 2019 alias
    for seed in (0, 1):
        store(spec, fake_result(spec, seed, value=199.0 if seed else 20.0))
    assert main(["run", "BMCSPL-A", "--seeds", "0", "1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("BMCSP-A: 1/2 runs solved")


def test_plot_writes_an_image(cache, tmp_path, capsys):
    for tag in ("BMCSP-A", "OSPL-A"):
        spec = get_spec(tag)
        for seed in (0, 1):
            store(spec, fake_result(spec, seed))
    one, two = tmp_path / "one.png", tmp_path / "two.png"
    assert main(["plot", "BMCSP-A", "--seeds", "0", "1", "-o", str(one)]) == 0
    assert main(["plot", "BMCSP-A", "OSPL-A", "--seeds", "0", "1", "-o", str(two)]) == 0
    assert one.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and two.stat().st_size > 1000
    assert f"wrote {two}" in capsys.readouterr().out

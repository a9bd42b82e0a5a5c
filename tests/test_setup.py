"""``scripts/venv.sh``, the first step of the set-up: it makes a working Python 3.11 ``.venv``, makes it again
when an earlier attempt left it broken, and says in one line what to install when it cannot."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "venv.sh"
PYTHON = shutil.which("python3.11") or sys.executable


def venv_script(folder: Path, python: str = PYTHON) -> subprocess.CompletedProcess:
    env = dict(os.environ, ACTEACH_PYTHON=python)
    return subprocess.run(["bash", str(SCRIPT), str(folder)], env=env, capture_output=True, text=True,
                          timeout=300)


def has_pip(folder: Path) -> bool:
    python = folder / ".venv" / "bin" / "python"
    return python.exists() and subprocess.run([str(python), "-m", "pip", "--version"],
                                              capture_output=True).returncode == 0


def test_a_missing_venv_is_made_with_pip(tmp_path):
    done = venv_script(tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert has_pip(tmp_path)


def test_a_venv_left_without_pip_is_made_again(tmp_path):
    subprocess.run([PYTHON, "-m", "venv", "--without-pip", str(tmp_path / ".venv")], check=True)
    assert not has_pip(tmp_path)
    done = venv_script(tmp_path)
    assert done.returncode == 0, done.stderr
    assert "has no pip" in done.stderr
    assert has_pip(tmp_path)


def test_a_venv_of_another_python_is_made_again(tmp_path):
    other = tmp_path / ".venv" / "bin" / "python"
    other.parent.mkdir(parents=True)
    other.write_text("#!/bin/sh\nexit 1\n")  # what a Python other than 3.11 answers to the version check
    other.chmod(0o755)
    done = venv_script(tmp_path)
    assert done.returncode == 0, done.stderr
    assert "not a Python 3.11 environment" in done.stderr
    assert has_pip(tmp_path)


def test_without_python_311_the_error_says_what_to_install(tmp_path):
    done = venv_script(tmp_path, python="/bin/false")
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        "setup: Python 3.11 is needed (/bin/false is not one); on Debian or Ubuntu: "
        "apt-get install python3.11 python3.11-venv, or set ACTEACH_PYTHON"]
    assert not (tmp_path / ".venv").exists()


def test_a_venv_module_without_pip_leaves_nothing_half_made(tmp_path):
    # Debian's python3.11 without python3.11-venv: venv makes .venv/bin/python, then fails to install pip.
    python = tmp_path / "python3.11"
    python.write_text(f'#!/bin/sh\nif [ "$1" = -m ] && [ "$2" = venv ]; then\n'
                      f'    {PYTHON} -m venv --without-pip "$3"\n    exit 1\nfi\nexec {PYTHON} "$@"\n')
    python.chmod(0o755)
    project = tmp_path / "project"
    project.mkdir()
    done = venv_script(project, python=str(python))
    assert done.returncode == 1
    assert "apt-get install python3.11-venv" in done.stderr
    assert not (project / ".venv").exists()


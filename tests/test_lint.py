"""The code as code: ruff's pycodestyle and pyflakes rules over the package, the tests, the scripts, the benchmarks,
the book's extensions and the notebooks (the rules and widths: pyproject.toml and the ruff.toml files beside it)."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    done = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                          cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr

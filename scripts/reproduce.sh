#!/usr/bin/env bash
# The main job: regenerate the eight experiments (5 seeds each, cached on disk) and render the book.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python -m acteach run
.venv/bin/python -m acteach run OSTWO-H-SL   # the design as described, which chapter 6 runs beside OSTWO-H
ACTEACH_PROGRESS=0 .venv/bin/jupyter-book build . -W --keep-going
echo "the book is in _build/html/index.html"

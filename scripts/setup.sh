#!/usr/bin/env bash
# Create .venv with Python 3.11 and install acteach with the exact versions of constraints.txt: the environment
# the published numbers come from.
#
#   bash scripts/setup.sh            # with the book tools, the test tools and Ray (the extras book,test,ray)
#   bash scripts/setup.sh book       # other extras, comma-separated; "" for the package alone
set -euo pipefail
cd "$(dirname "$0")/.."
extras=${1-book,test,ray}

bash scripts/venv.sh
.venv/bin/python -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".${extras:+[$extras]}"

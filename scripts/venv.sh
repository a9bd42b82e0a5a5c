#!/usr/bin/env bash
# Make DIR/.venv (default: the repository's) a working Python 3.11 environment with pip, creating it when it is
# missing and creating it again when it is broken: a `python -m venv` that failed half-way (Debian and Ubuntu ship
# venv's pip in a package of its own, python3.11-venv) leaves a .venv/bin/python without pip, and a .venv made by
# another Python cannot install the lock.
#
#   bash scripts/venv.sh [DIR]
#
# The Python is $ACTEACH_PYTHON, else the first 3.11 of python3.11 and python3 on PATH.
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"

is_python_311() {  # COMMAND: whether it runs and is a Python 3.11
    command -v "$1" >/dev/null 2>&1 && "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null
}

if [ -n "${ACTEACH_PYTHON:-}" ]; then
    candidates=("$ACTEACH_PYTHON")
else
    candidates=(python3.11 python3)
fi
python=""
for candidate in "${candidates[@]}"; do
    if is_python_311 "$candidate"; then
        python=$candidate
        break
    fi
done
if [ -z "$python" ]; then
    echo "setup: Python 3.11 is needed (${candidates[*]} is not one);" \
         "on Debian or Ubuntu: apt-get install python3.11 python3.11-venv, or set ACTEACH_PYTHON" >&2
    exit 1
fi

if [ -e .venv ]; then
    if ! is_python_311 .venv/bin/python; then
        echo "setup: .venv is not a Python 3.11 environment; making it again" >&2
        rm -rf .venv
    elif ! .venv/bin/python -m pip --version >/dev/null 2>&1; then
        echo "setup: .venv has no pip (an earlier 'python -m venv' failed half-way); making it again" >&2
        rm -rf .venv
    fi
fi
if [ ! -e .venv ]; then
    if ! "$python" -m venv .venv >/dev/null 2>&1 || ! .venv/bin/python -m pip --version >/dev/null 2>&1; then
        rm -rf .venv
        echo "setup: '$python -m venv' cannot make an environment with pip;" \
             "on Debian or Ubuntu: apt-get install python3.11-venv" >&2
        exit 1
    fi
fi

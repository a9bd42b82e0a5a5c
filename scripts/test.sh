#!/usr/bin/env bash
# The whole test suite: every notebook re-executed under nbval on the book's stored results and compared output by
# output, a sample of those results retrained from scratch bit for bit (tests/test_stored_results.py), the unit
# tests, a fresh Colab-like Python 3.13 runtime that installs acteach through the notebooks' install cell and runs
# every notebook (tests/test_fresh_runtime.py; pyenv's 3.13.0 or $ACTEACH_FRESH_PYTHON), the book build and the
# browser check of every page.
#
# Three groups run side by side, each in its own pytest process, because each leaves most of the machine idle for
# part of its time (the fresh runtime mostly waits for pip's downloads, the notebooks and the book use one core):
# the notebooks and the book; the unit tests and the retrained results; the fresh runtime. Each group's output is
# printed when it ends; the command fails if any group fails. Arguments are passed to a single pytest run instead
# (bash scripts/test.sh tests/test_store.py -q).
set -euo pipefail
cd "$(dirname "$0")/.."

chromium_log=$(mktemp)
browser=${ACTEACH_CHROMIUM:-$(command -v chromium chromium-browser google-chrome google-chrome-stable | head -n 1 || true)}
if [ -z "$browser" ]; then  # Debian's chromium, installed beside the Python set-up
    sudo=""
    [ "$(id -u)" = 0 ] || sudo=sudo
    ($sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) \
        >"$chromium_log" 2>&1 &
    chromium_pid=$!
fi
bash scripts/setup.sh
if [ -n "${chromium_pid:-}" ] && ! wait "$chromium_pid"; then
    cat "$chromium_log" >&2
    echo "test.sh: no Chromium or Chrome found, and 'apt-get install chromium' failed (on Ubuntu it is a snap:" \
         "snap install chromium); install one, or set ACTEACH_CHROMIUM to its path" >&2
    exit 1
fi

pytest=(.venv/bin/python -m pytest -p no:cacheprovider)
if [ $# -gt 0 ]; then
    exec "${pytest[@]}" --nbval --nbval-current-env "$@"
fi

logs=$(mktemp -d)
start=$(date +%s)
declare -A pids
run_group() {  # NAME PYTEST-ARGUMENTS...: one group, in the background, its output into a log of its own
    local name=$1
    shift
    "${pytest[@]}" "$@" >"$logs/$name" 2>&1 &
    pids[$name]=$!
}
run_group notebooks-and-book --nbval --nbval-current-env notebooks tests/test_book.py
run_group units tests --deselect tests/test_book.py --deselect tests/test_fresh_runtime.py
run_group fresh-runtime tests/test_fresh_runtime.py

failed=0
for name in notebooks-and-book units fresh-runtime; do
    if wait "${pids[$name]}"; then status=passed; else status=FAILED; failed=1; fi
    echo "===== $name: $status (done $(( $(date +%s) - start )) s after the tests started) ====="
    cat "$logs/$name"
done
exit $failed

#!/usr/bin/env bash
# The main job: retrain every run the book shows, from scratch, and prove that the book still comes out of them.
#   1. the eight experiments, the book's 30 seeds each, and OSTWO-H as the essay describes it, compared with the
#      2019 runs (the report);
#   2. every notebook re-executed on those runs under nbval, training what else it shows (variants, the details
#      chapter's sweeps), and every output compared with the committed one;
#   3. every stored run (acteach/data) compared with its retrained twin, bit for bit, training what is still missing
#      (the class-mode runs);
#   4. the book rendered to _build/html.
# Runs are cached on disk (~/.cache/acteach or $ACTEACH_CACHE): an interrupted job picks up where it stopped.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export ACTEACH_REPLAY=0  # train, never replay the stored results
.venv/bin/python -m acteach run BMCSP-A BMCSPN-NoD-A BBSPL-A BSHA-A OSPL-A OSPL3L-A OSHA-A OSTWO-H OSTWO-H-SL
.venv/bin/python -m acteach report
ACTEACH_TEST_CACHE=$(.venv/bin/python -c "from acteach.settings import cache_dir; print(cache_dir())") \
    .venv/bin/python -m pytest --nbval --nbval-current-env --nbval-cell-timeout=7200 notebooks -q -p no:cacheprovider
.venv/bin/python scripts/record_results.py --check
ACTEACH_PROGRESS=0 .venv/bin/jupyter-book build . -W --keep-going
echo "every stored run retrained bit for bit; the book is in _build/html/index.html"

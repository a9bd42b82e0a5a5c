"""Test-session setup for the unit tests and the notebooks (nbval).

acteach is imported before anything loads torch or numpy, so that this process, and every
notebook kernel it starts, computes on the pinned CPU path. Every session starts from an
empty results cache, progress bars stay off (the suite compares outputs), and the
notebooks replay their runs from the book's stored results (``ACTEACH_REPLAY=1``, unless
set otherwise): ``tests/test_stored_results.py`` retrains a sample of those runs in the
same session and requires them bit for bit, so what nbval compares rests on runs this
code computes.
"""

import atexit
import os
import shutil
import tempfile

import acteach  # noqa: F401  (sets the CPU pinning variables before torch and numpy initialise)

os.environ["ACTEACH_PROGRESS"] = "0"
os.environ.setdefault("ACTEACH_REPLAY", "1")
# CI names an empty directory (ACTEACH_TEST_CACHE) to publish the book from the runs the
# suite verified.
if os.environ.get("ACTEACH_TEST_CACHE"):
    os.environ["ACTEACH_CACHE"] = os.environ["ACTEACH_TEST_CACHE"]
else:
    os.environ["ACTEACH_CACHE"] = tempfile.mkdtemp(prefix="acteach-test-cache-")
    atexit.register(shutil.rmtree, os.environ["ACTEACH_CACHE"], ignore_errors=True)

"""The package's settings, in one place. Each is an environment variable, because the
worker processes, a Ray job and a notebook's kernel inherit the environment; the command
line's flags of the same names set them for its own run.

=========================  ========================================================
``ACTEACH_QUICK=1``        each experiment's quick version (a few short epochs): a
                           demonstration in class, or a test of the code
``ACTEACH_CACHE=DIR``      the results cache (default ``$XDG_CACHE_HOME/acteach``,
                           else ``~/.cache/acteach``)
``ACTEACH_REPLAY=1``       take a run the cache lacks from the book's stored results
                           (:mod:`acteach.store`) instead of training it
``ACTEACH_PROGRESS=0|1``   progress bars off or on (default: on in a terminal or a
                           notebook, off in logs and tests)
``ACTEACH_RAY_ADDRESS``    train on the Ray cluster at this address
                           (:mod:`acteach.cluster`) instead of this machine
=========================  ========================================================
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping
from pathlib import Path

from . import cpu

QUICK = "ACTEACH_QUICK"
CACHE = "ACTEACH_CACHE"
REPLAY = "ACTEACH_REPLAY"
PROGRESS = "ACTEACH_PROGRESS"
RAY_ADDRESS = "ACTEACH_RAY_ADDRESS"


def quick() -> bool:
    """Whether to train each experiment's quick version (``ACTEACH_QUICK=1``)."""
    return os.environ.get(QUICK) == "1"


def cache_dir() -> Path:
    """``$ACTEACH_CACHE``, else ``$XDG_CACHE_HOME/acteach``, else ``~/.cache/acteach``."""
    if os.environ.get(CACHE):
        return Path(os.environ[CACHE])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "acteach"


def replay() -> bool:
    """Whether runs the cache lacks come from the book's stored results
    (``ACTEACH_REPLAY`` set to anything but 0)."""
    return os.environ.get(REPLAY, "0") not in ("", "0")


def progress() -> bool | None:
    """``ACTEACH_PROGRESS=1`` or ``=0``, else None: let the caller guess whether a person
    is watching."""
    setting = os.environ.get(PROGRESS)
    return setting == "1" if setting in ("0", "1") else None


def ray_address() -> str | None:
    """The Ray cluster to train on (``ACTEACH_RAY_ADDRESS``), or None for this machine."""
    return os.environ.get(RAY_ADDRESS) or None


def overridden(values: Mapping[str, str | None]
               ) -> contextlib.AbstractContextManager[None]:
    """Within the block, each variable of ``values`` set to its value (None leaves it as
    it is), for this process and those it starts; afterwards, as they were."""
    return cpu.environment_set({name: value for name, value in values.items()
                                if value is not None})

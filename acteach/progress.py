"""Progress bars: shown to a person (a terminal, a notebook), silent for logs,
CI and the test suite."""

from __future__ import annotations

import importlib.util
import os
import sys


def interactive() -> bool:
    """A Jupyter kernel or a terminal; ``ACTEACH_PROGRESS=0`` or ``=1`` overrides
    the guess."""
    setting = os.environ.get("ACTEACH_PROGRESS")
    if setting in ("0", "1"):
        return setting == "1"
    return _in_notebook() or sys.stderr.isatty()


def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ipython = shell.get_ipython()
    return ipython is not None and type(ipython).__name__ == "ZMQInteractiveShell"


def progress_bar(total: int, enabled: bool | None = None, **options):
    """A tqdm bar (the notebook widget inside Jupyter, where ipywidgets draws it;
    text elsewhere); ``enabled=None`` means :func:`interactive`."""
    shown = interactive() if enabled is None else enabled
    if shown and _in_notebook() and importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.notebook import tqdm
    else:
        from tqdm import tqdm
    return tqdm(total=total, disable=not shown, **options)

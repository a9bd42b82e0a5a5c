"""Progress bars: shown to a person (a terminal, a notebook), silent for logs,
CI and the test suite."""

from __future__ import annotations

import importlib.util
import sys

from . import settings


def interactive() -> bool:
    """A Jupyter kernel or a terminal; ``ACTEACH_PROGRESS=0`` or ``=1`` overrides
    the guess (:func:`acteach.settings.progress`)."""
    setting = settings.progress()
    return (_in_notebook() or sys.stderr.isatty()) if setting is None else setting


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

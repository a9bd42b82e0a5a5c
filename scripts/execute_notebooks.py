"""Execute the companion notebooks in place, so that their stored outputs are the ones nbval compares.

Usage (from anywhere)::

    python scripts/execute_notebooks.py                      # every notebooks/*.ipynb, full reproduction
    ACTEACH_QUICK=1 python scripts/execute_notebooks.py      # quick versions, for a fast check while writing
    python scripts/execute_notebooks.py notebooks/critic_targets.ipynb   # only some notebooks

Each notebook runs in a fresh ``python3`` kernel whose working directory is ``notebooks/``, with a time limit of
1800 s per cell and with progress bars off (``ACTEACH_PROGRESS=0``). Training results come from the cache
(``$ACTEACH_CACHE`` or ``~/.cache/acteach``); what is not cached is trained, on every core.

The written file depends on the notebook's code and on what the code prints, nothing else: no timing metadata,
no widget state, one stream output per consecutive stream, a fixed notebook metadata block. Executing an
unchanged notebook again against the same results therefore leaves the file byte for byte as it was (the file is
not even rewritten).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
CELL_TIMEOUT = 1800
KERNEL = "python3"

NOTEBOOK_METADATA = {
    "kernelspec": {"display_name": "Python 3 (ipykernel)", "language": "python", "name": KERNEL},
    "language_info": {
        "codemirror_mode": {"name": "ipython", "version": 3},
        "file_extension": ".py",
        "mimetype": "text/x-python",
        "name": "python",
        "nbconvert_exporter": "python",
        "pygments_lexer": "ipython3",
    },
}
"""The metadata every executed notebook carries (no Python patch version, no widget state)."""

VOLATILE_CELL_METADATA = ("execution", "ExecuteTime", "collapsed", "scrolled")


def merge_streams(outputs: list) -> list:
    """Join consecutive stream outputs of the same stream: how a print is split into messages is timing."""
    merged: list = []
    for output in outputs:
        if (output.get("output_type") == "stream" and merged and merged[-1].get("output_type") == "stream"
                and merged[-1].get("name") == output.get("name")):
            merged[-1]["text"] = merged[-1]["text"] + output["text"]
        else:
            merged.append(output)
    return merged


def normalise(notebook: nbformat.NotebookNode) -> None:
    """Remove everything from an executed notebook that would differ between two executions of it."""
    notebook.metadata = nbformat.from_dict(NOTEBOOK_METADATA)
    notebook.nbformat, notebook.nbformat_minor = 4, 5
    for cell in notebook.cells:
        for key in VOLATILE_CELL_METADATA:
            cell.metadata.pop(key, None)
        if cell.cell_type == "code":
            cell.outputs = merge_streams(cell.outputs)


def kernel_environment() -> None:
    """The kernel inherits this process's environment: progress bars off, and the package importable."""
    os.environ["ACTEACH_PROGRESS"] = "0"
    paths = [str(REPO), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    os.environ["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))


def execute(path: Path) -> bool:
    """Execute one notebook in place; returns whether the file changed."""
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name=KERNEL, record_timing=False,
                            allow_errors=False, resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    normalise(notebook)
    nbformat.validate(notebook)
    text = nbformat.writes(notebook)
    if not text.endswith("\n"):
        text += "\n"
    if path.read_text(encoding="utf-8") == text:
        return False
    path.write_text(text, encoding="utf-8")
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="notebooks to execute (default: every notebooks/*.ipynb)")
    args = parser.parse_args(argv)
    paths = [path.resolve() for path in args.notebooks] or sorted(NOTEBOOKS.glob("*.ipynb"))
    if not paths:
        print(f"no notebooks in {NOTEBOOKS}", file=sys.stderr)
        return 1
    kernel_environment()
    mode = "quick" if os.environ.get("ACTEACH_QUICK") == "1" else "full"
    for path in paths:
        start = time.monotonic()
        changed = execute(path)
        print(f"{path.name}: executed ({mode}) in {time.monotonic() - start:.0f} s, "
              f"{'updated' if changed else 'unchanged'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

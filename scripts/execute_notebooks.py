"""Execute the companion notebooks in place, so that their stored outputs are the ones nbval compares.

Usage (from anywhere)::

    python scripts/execute_notebooks.py                      # every notebooks/*.ipynb, full reproduction
    ACTEACH_QUICK=1 python scripts/execute_notebooks.py      # quick versions, for a fast check while writing
    python scripts/execute_notebooks.py notebooks/critic_targets.ipynb   # only some notebooks
    python scripts/execute_notebooks.py --stamp-only         # only (re)write the generated first cells
    python scripts/execute_notebooks.py --install-ref <commit>   # install cells pinned to a commit or a tag
    python scripts/execute_notebooks.py --check-source OWNER/NAME   # can the install cells install, published there?

Every notebook starts with two generated cells, written here before it executes (replacing earlier ones, so
stamping twice changes nothing): an install cell, which installs acteach from ``repository.url`` of
``_config.yml`` at ``repository.branch``, the branch the launch buttons open the notebooks from (or the commit or
tag given with ``--install-ref``), where acteach of ``pyproject.toml``'s version is not installed, as on Colab,
showing pip's progress and naming a source that does not exist in one line, and is silent where it is installed;
and the report of
:func:`acteach.provenance.report_environment`. ``ACTEACH_INSTALL_SOURCE`` overrides the install cell's source
at run time (``git+file:///path/to/clone@<commit>`` installs from a local clone).

Each notebook runs in a fresh ``python3`` kernel whose working directory is ``notebooks/``, with a time limit of
1800 s per cell and with progress bars off (``ACTEACH_PROGRESS=0``). Runs are replayed from the book's stored
results (``ACTEACH_REPLAY=1``, as under nbval) or come from the cache (``$ACTEACH_CACHE`` or
``~/.cache/acteach``); what is in neither is trained, on every core. ``ACTEACH_REPLAY=0`` trains what the cache
lacks.

The written file depends on the notebook's code and on what the code prints, nothing else: no timing metadata,
no widget state, one stream output per consecutive stream, a fixed notebook metadata block. Executing an
unchanged notebook again against the same results therefore leaves the file byte for byte as it was (the file is
not even rewritten).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import nbformat
import yaml
from nbclient import NotebookClient
from packaging.specifiers import SpecifierSet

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

INSTALL_TAG, ENVIRONMENT_TAG = "acteach-install", "acteach-environment"
"""Tags (and cell ids) of the two generated cells; the install cell is also removed from the rendered book."""

INSTALL_CELL = '''\
# Installs acteach {version} where it is missing (Colab, Binder, a fresh environment), from
# the branch this notebook comes from; where acteach {version} is installed, does nothing.
import importlib.metadata
import os
import subprocess
import sys

ACTEACH_SOURCE = os.environ.get("ACTEACH_INSTALL_SOURCE",
                                "{source}")
NO_NETWORK = ("Could not resolve host", "Failed to establish a new connection",
              "Temporary failure in name resolution", "Network is unreachable",
              "Failed to connect", "Connection refused")
NO_SUCH_SOURCE = ("Repository not found", "could not read Username",
                  "does not appear to be a git", "did not match any file(s) known to git",
                  "couldn't find remote ref")


class SetupError(Exception):
    def _render_traceback_(self):  # Jupyter shows the message alone, without a traceback
        return [f"SetupError: {{self}}"]


def installed_version():
    # the installed distribution's: a folder named acteach is not an install
    try:
        return importlib.metadata.version("acteach")
    except importlib.metadata.PackageNotFoundError:
        return None


if installed_version() != "{version}":
    if not {lowest} <= sys.version_info[:2] <= {highest}:
        raise SetupError("acteach supports Python {supported}; this kernel runs Python "
                         f"{{sys.version.split()[0]}}")
    print(f"Installing acteach {version} from {{ACTEACH_SOURCE}} (torch included: minutes) ...")
    pip = subprocess.Popen([sys.executable, "-m", "pip", "install", "--retries", "1",
                            "--progress-bar", "off", ACTEACH_SOURCE],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           env=dict(os.environ, GIT_TERMINAL_PROMPT="0"))  # never ask
    lines = []
    for line in pip.stdout:  # pip's progress, a line per package
        lines.append(line)
        if line.startswith(("Collecting", "Downloading", "Successfully")):
            print(line.rstrip(), flush=True)
    output = "".join(lines)
    if pip.wait() != 0 and any(sign in output for sign in NO_NETWORK):
        raise SetupError("no network, so acteach could not be downloaded; "
                         "install it by hand where there is one: "
                         f"pip install \\"{{ACTEACH_SOURCE}}\\" "
                         "(or pip install . in a copy of the repository)")
    if pip.returncode != 0 and any(sign in output for sign in NO_SUCH_SOURCE):
        raise SetupError(f"{{ACTEACH_SOURCE}} does not exist (the repository, or the "
                         "branch, tag or commit after @, is missing or private): set "
                         "ACTEACH_INSTALL_SOURCE to one that exists")
    if pip.returncode != 0:
        raise SetupError(f"pip could not install acteach from {{ACTEACH_SOURCE}}:\\n"
                         f"{{output.strip()}}")
    importlib.invalidate_caches()'''

ENVIRONMENT_CELL = """\
from acteach.provenance import report_environment

report_environment()  # the environment the book was computed in?"""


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


def install_source(ref: str | None = None) -> str:
    """The install cell's pip requirement: ``git+<repository.url>@<ref>``, the ref defaulting to
    ``repository.branch``: the branch the launch buttons open the notebooks from, so that a notebook installs the
    package of its own branch."""
    config = yaml.safe_load((REPO / "_config.yml").read_text(encoding="utf-8"))
    return f"git+{config['repository']['url']}@{ref or config['repository']['branch']}"


def source_problem(url: str, ref: str, expected_url: str | None = None) -> str | None:
    """Why ``git+<url>@<ref>`` cannot be what the published notebooks install, or None: ``url`` is not the repository
    the book is published from (``expected_url``), or has no branch or tag ``ref`` (``git ls-remote``)."""
    if expected_url is not None and url.rstrip("/").removesuffix(".git") != expected_url.rstrip("/"):
        return (f"_config.yml's repository.url is {url}, but the book is published from {expected_url}: the install "
                "cells would install another repository's code; set repository.url")
    listed = subprocess.run(["git", "ls-remote", "--heads", "--tags", url, ref], capture_output=True, text=True,
                            env=dict(os.environ, GIT_TERMINAL_PROMPT="0"))
    if listed.returncode != 0:
        return f"{url} cannot be read ({(listed.stderr.strip().splitlines() or ['git ls-remote failed'])[-1]})"
    if not listed.stdout.strip():
        return f"{url} has no branch or tag {ref}: the install cells, which install from it, would fail"
    return None


def version() -> str:
    """The package's version, as ``pyproject.toml`` states it."""
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]


def supported_pythons() -> list[str]:
    """The Python versions (3.x) that pyproject's ``requires-python`` admits."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    allowed = SpecifierSet(project["requires-python"])
    return [f"3.{minor}" for minor in range(40) if f"3.{minor}.0" in allowed]


def stamped_cells(ref: str | None = None) -> list[nbformat.NotebookNode]:
    """The two generated cells every notebook starts with (without outputs)."""
    versions = supported_pythons()
    lowest, highest = (tuple(map(int, version.split("."))) for version in (versions[0], versions[-1]))
    install = INSTALL_CELL.format(source=install_source(ref), version=version(), lowest=lowest, highest=highest,
                                  supported=f"{versions[0]} to {versions[-1]}")
    cells = []
    for tag, source, tags in ((INSTALL_TAG, install, [INSTALL_TAG, "remove-cell"]),
                              (ENVIRONMENT_TAG, ENVIRONMENT_CELL, [ENVIRONMENT_TAG])):
        cell = nbformat.v4.new_code_cell(source, metadata={"tags": tags})
        cell.id = tag
        cells.append(cell)
    return cells


def is_stamped(cell: nbformat.NotebookNode) -> bool:
    return bool({INSTALL_TAG, ENVIRONMENT_TAG} & set(cell.metadata.get("tags", [])))


def stamp(notebook: nbformat.NotebookNode, ref: str | None = None) -> None:
    """Put the generated cells before the notebook's first code cell, replacing the ones already there."""
    cells = [cell for cell in notebook.cells if not is_stamped(cell)]
    first_code = next((index for index, cell in enumerate(cells) if cell.cell_type == "code"), len(cells))
    notebook.cells = cells[:first_code] + stamped_cells(ref) + cells[first_code:]


def kernel_environment() -> None:
    """The kernel inherits this process's environment: progress bars off, the package importable, the CPU math
    path pinned from the start, and the runs replayed from the book's stored results unless ``ACTEACH_REPLAY``
    says otherwise, as under nbval."""
    from acteach import cpu

    os.environ["ACTEACH_PROGRESS"] = "0"
    os.environ.setdefault("ACTEACH_REPLAY", "1")
    for name, value in cpu.worker_environment().items():
        os.environ.setdefault(name, value)
    paths = [str(REPO), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    os.environ["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))


def run(notebook: nbformat.NotebookNode, allow_errors: bool = False) -> None:
    """Execute a notebook in memory, as nbval does (working directory ``notebooks/``); with ``allow_errors``, a cell
    that raises does not stop the cells after it."""
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name=KERNEL, record_timing=False,
                            allow_errors=allow_errors, resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()


def run_stamped_cells(notebook: nbformat.NotebookNode) -> None:
    """Execute only the generated cells (in a notebook of their own) and store their outputs; the execution
    counts of the cells that ran before are renumbered after them, as a full execution would number them."""
    stamped = [cell for cell in notebook.cells if is_stamped(cell)]
    run(nbformat.v4.new_notebook(cells=stamped))
    executed = [cell for cell in notebook.cells if cell.cell_type == "code" and cell.execution_count is not None]
    for count, cell in enumerate(executed, start=1):
        cell.execution_count = count


def write(path: Path, notebook: nbformat.NotebookNode) -> bool:
    """Write an executed notebook without what differs between executions; returns whether the file changed."""
    normalise(notebook)
    nbformat.validate(notebook)
    text = nbformat.writes(notebook)
    if not text.endswith("\n"):
        text += "\n"
    if path.read_text(encoding="utf-8") == text:
        return False
    path.write_text(text, encoding="utf-8")
    return True


def execute(path: Path, ref: str | None = None, stamp_only: bool = False) -> bool:
    """Stamp and execute one notebook in place (or only its generated cells); returns whether the file changed."""
    notebook = nbformat.read(path, as_version=4)
    stamp(notebook, ref)
    (run_stamped_cells if stamp_only else run)(notebook)
    return write(path, notebook)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="notebooks to execute (default: every notebooks/*.ipynb)")
    parser.add_argument("--stamp-only", action="store_true",
                        help="only write the generated first cells and their outputs; run nothing else")
    parser.add_argument("--install-ref", metavar="REF",
                        help="tag or commit the install cells install (default: repository.branch of _config.yml)")
    parser.add_argument("--check-source", metavar="OWNER/NAME",
                        help="check that the install cells install from the GitHub repository OWNER/NAME, at a ref "
                             "it has, and exit")
    args = parser.parse_args(argv)
    if args.check_source:
        config = yaml.safe_load((REPO / "_config.yml").read_text(encoding="utf-8"))["repository"]
        problem = source_problem(config["url"], config["branch"], f"https://github.com/{args.check_source}")
        print(problem or f"the install cells install from {install_source()}, which exists",
              file=sys.stderr if problem else sys.stdout)
        return 1 if problem else 0
    paths = [path.resolve() for path in args.notebooks] or sorted(NOTEBOOKS.glob("*.ipynb"))
    if not paths:
        print(f"no notebooks in {NOTEBOOKS}", file=sys.stderr)
        return 1
    kernel_environment()
    from acteach import settings  # after the kernels' environment is set

    mode = "stamped cells" if args.stamp_only else "quick" if settings.quick() else "full"
    for path in paths:
        start = time.monotonic()
        changed = execute(path, args.install_ref, args.stamp_only)
        print(f"{path.name}: executed ({mode}) in {time.monotonic() - start:.0f} s, "
              f"{'updated' if changed else 'unchanged'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

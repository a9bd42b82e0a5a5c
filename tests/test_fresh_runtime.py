"""A fresh Colab-like runtime: a new Python 3.13 environment, acteach installed by the notebooks' own install cell,
every notebook executed from its first cell to its last in class mode.

What Colab gives a student is a recent Python with Jupyter's kernel preinstalled and no acteach. The test builds
that: ``python3.13 -m venv`` (pyenv's 3.13.0 through ``PYENV_VERSION=3.13.0``, or the interpreter named by
``$ACTEACH_FRESH_PYTHON``), then pip installs the newest ipykernel and ipywidgets into it. The kernel starts in an
empty working directory (Colab's ``/content``) with an empty results cache and none of this repository on its
path. The notebooks' first cell installs acteach the way it does on Colab, ``pip install <source>``, with the
source overridden by ``ACTEACH_INSTALL_SOURCE``: ``git+file://<copy>@<commit>``, a git commit of this working
tree (on a clean clone, HEAD), so pip builds a regular, non-editable install with the package data and pulls the
newest versions that the dependency ranges allow. Then every notebook runs in order with ``ACTEACH_QUICK=1``,
replaying its runs from the book's stored results, which the package carries (``ACTEACH_REPLAY=1``; they are
the pinned environment's, and replay needs only the same training code): what this proves is that the notebooks'
install, analysis and plots work on those versions. That training works on them too is shown apart, by training
the quick versions of a batch and an online experiment there; whether their bits are the book's is printed for
the log, not required.

Before that, the install cell runs once with a source on a closed local port: without a network it must say so in
one line. Everything lives in one temporary directory, removed at the end (the environment alone is 4 GB:
PyPI's torch brings CUDA's libraries). The time is mostly pip's downloads, which pip's cache shortens where its
index lets it cache.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]
FRESH_PYTHON = os.environ.get("ACTEACH_FRESH_PYTHON", "python3.13")
FRESH_VERSION = "3.13"
KERNEL = "fresh-runtime"
PROJECT_VERSION = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
CELL_TIMEOUT = 1200
CLOSED_PORT_SOURCE = "git+http://127.0.0.1:9/acteach.git"  # port 9 (discard): nothing listens there

HIDDEN_VARIABLES = ("ACTEACH_", "PYTHON", "VIRTUAL_ENV", "JUPYTER", "IPYTHON", "MPL", "PYENV", "MKL_", "ATEN_",
                    "OMP_", "OPENBLAS_", "NPY_", "PIP_REQUIRE_VIRTUALENV")
"""What this test session sets that a fresh runtime would not have (the results cache, the CPU pinning, ...)."""


@dataclass
class Runtime:
    root: Path
    python: Path
    source: str
    timings: dict[str, float] = field(default_factory=dict)

    def kernel_environment(self, source: str) -> dict[str, str]:
        env = {name: value for name, value in os.environ.items() if not name.startswith(HIDDEN_VARIABLES)}
        env.update(ACTEACH_QUICK="1", ACTEACH_REPLAY="1", ACTEACH_CACHE=str(self.root / "cache"),
                   ACTEACH_INSTALL_SOURCE=source,
                   PATH=f"{self.python.parent}{os.pathsep}{env.get('PATH', '')}",
                   JUPYTER_DATA_DIR=str(self.root / "jupyter"), IPYTHONDIR=str(self.root / "ipython"),
                   MPLCONFIGDIR=str(self.root / "matplotlib"))
        return env

    def execute(self, notebook: nbformat.NotebookNode, source: str, allow_errors: bool = False) -> None:
        """Run a notebook in a kernel of the fresh environment, in the empty working directory."""
        workdir = self.root / "content"
        workdir.mkdir(exist_ok=True)
        manager = KernelManager(kernel_name=KERNEL,
                                kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(self.root / "kernels")]))
        client = NotebookClient(notebook, km=manager, timeout=CELL_TIMEOUT, allow_errors=allow_errors,
                                resources={"metadata": {"path": str(workdir)}})
        try:
            client.execute(env=self.kernel_environment(source))
        finally:  # nbclient stops only the kernels of managers it made itself
            if manager.has_kernel:
                manager.shutdown_kernel(now=True)


def run(command: list[str], **options) -> subprocess.CompletedProcess:
    completed = subprocess.run(command, capture_output=True, text=True, **options)
    if completed.returncode != 0:
        pytest.fail(f"{' '.join(map(str, command))} failed ({completed.returncode}):\n{completed.stderr[-3000:]}",
                    pytrace=False)
    return completed


def snapshot(destination: Path) -> str:
    """A git repository holding this working tree's files (tracked and new, not ignored); returns its commit."""
    names = run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO).stdout
    for name in filter(None, names.split("\0")):
        path = REPO / name
        if path.is_file():  # a tracked file deleted in the working tree is left out, as a commit would
            (destination / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, destination / name)
    git = ["git", "-C", str(destination), "-c", "user.name=acteach", "-c", "user.email=acteach@localhost"]
    run([*git, "init", "-q"])
    run([*git, "add", "-A"])
    run([*git, "commit", "-q", "--no-gpg-sign", "-m", "working tree"])
    return run([*git, "rev-parse", "HEAD"]).stdout.strip()


def fresh_python() -> str:
    env = dict(os.environ, PYENV_VERSION=f"{FRESH_VERSION}.0")
    found = shutil.which(FRESH_PYTHON)
    if found is None:
        pytest.fail(f"{FRESH_PYTHON} not found: install Python {FRESH_VERSION} (pyenv install {FRESH_VERSION}.0) "
                    "or name an interpreter in ACTEACH_FRESH_PYTHON", pytrace=False)
    version = run([found, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], env=env).stdout.strip()
    if version != FRESH_VERSION:
        pytest.fail(f"{found} is Python {version}, not {FRESH_VERSION}", pytrace=False)
    return found


@pytest.fixture(scope="module")
def runtime():
    root = Path(tempfile.mkdtemp(prefix="acteach-fresh-runtime-"))
    try:
        start = time.monotonic()
        (root / "source").mkdir()
        commit = snapshot(root / "source")
        interpreter = fresh_python()
        run([interpreter, "-m", "venv", str(root / "venv")], env=dict(os.environ, PYENV_VERSION=f"{FRESH_VERSION}.0"))
        python = root / "venv" / "bin" / "python"
        # Colab's preinstalled Jupyter: the kernel and the widgets (tqdm draws its notebook bars with them).
        run([str(python), "-m", "pip", "install", "--quiet", "ipykernel", "ipywidgets"])
        kernel = root / "kernels" / KERNEL
        kernel.mkdir(parents=True)
        spec = {"argv": [str(python), "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": f"fresh Python {FRESH_VERSION}", "language": "python"}
        (kernel / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
        fresh = Runtime(root, python, f"git+file://{root / 'source'}@{commit}")
        fresh.timings["environment"] = time.monotonic() - start
        yield fresh
        print("\nfresh runtime, seconds: " + ", ".join(f"{name} {seconds:.0f}"
                                                       for name, seconds in fresh.timings.items()))
    finally:
        shutil.rmtree(root, ignore_errors=True)


def install_cell() -> nbformat.NotebookNode:
    notebook = nbformat.read(sorted((REPO / "notebooks").glob("*.ipynb"))[0], as_version=4)
    return next(cell for cell in notebook.cells if "acteach-install" in cell.metadata.get("tags", []))


def test_without_network_the_install_cell_says_so_in_one_line(runtime):
    """(Runs before the notebooks install acteach: once it is installed, the cell does nothing.)"""
    notebook = nbformat.v4.new_notebook(cells=[install_cell()])
    runtime.execute(notebook, CLOSED_PORT_SOURCE, allow_errors=True)
    errors = [output for output in notebook.cells[0].outputs if output.output_type == "error"]
    assert len(errors) == 1, notebook.cells[0].outputs
    assert errors[0].ename == "SetupError"
    assert len(errors[0].traceback) == 1
    assert errors[0].traceback[0].startswith(
        "SetupError: no network, so acteach could not be downloaded; install it by hand where there is one: "
        f'pip install "{CLOSED_PORT_SOURCE}"')


def test_a_source_that_does_not_exist_is_named_in_one_line(runtime):
    """(Before the notebooks install acteach.) A repository without the branch, tag or commit asked for: the copy of
    this working tree, at a ref it does not have."""
    missing = runtime.source.rpartition("@")[0] + "@no-such-ref"
    notebook = nbformat.v4.new_notebook(cells=[install_cell()])
    runtime.execute(notebook, missing, allow_errors=True)
    errors = [output for output in notebook.cells[0].outputs if output.output_type == "error"]
    assert len(errors) == 1 and len(errors[0].traceback) == 1, notebook.cells[0].outputs
    assert errors[0].traceback[0] == (
        f"SetupError: {missing} does not exist (the repository, or the branch, tag or commit after @, is missing or "
        "private): set ACTEACH_INSTALL_SOURCE to one that exists")


def test_every_notebook_runs_start_to_end_after_installing_itself(runtime):
    paths = sorted((REPO / "notebooks").glob("*.ipynb"))
    executed = {}
    for path in paths:
        notebook = nbformat.read(runtime.root / "source" / "notebooks" / path.name, as_version=4)
        start = time.monotonic()
        runtime.execute(notebook, runtime.source)
        runtime.timings[path.stem] = time.monotonic() - start
        executed[path.name] = notebook

    def text_of(notebook, tag):
        cell = next(cell for cell in notebook.cells if tag in cell.metadata.get("tags", []))
        return "".join(output.get("text", "") for output in cell.outputs)

    first, *later = executed.values()
    print("\n" + text_of(first, "acteach-environment"), end="")  # the versions the ranges gave, for the log
    install = next(cell for cell in first.cells if "acteach-install" in cell.metadata.get("tags", []))
    started, ended = (datetime.fromisoformat(install.metadata.execution[key].replace("Z", "+00:00"))
                      for key in ("iopub.execute_input", "shell.execute_reply"))
    runtime.timings["of which the install cell"] = (ended - started).total_seconds()
    shown = text_of(first, "acteach-install").splitlines()
    assert shown[0] == f"Installing acteach {PROJECT_VERSION} from {runtime.source} (torch included: minutes) ..."
    assert shown[1].startswith("Collecting") and "acteach" in shown[-1] and shown[-1].startswith("Successfully")
    assert all(text_of(notebook, "acteach-install") == "" for notebook in later), "installed, yet not silent"
    replayed = [name for name, notebook in executed.items() for cell in notebook.cells
                if "compare_with_book(" in cell.source and "replayed from the book's stored results"
                in "".join(output.get("text", "") for output in cell.get("outputs", []))]
    assert replayed, "no notebook replayed the stored results: the training code reads differently on this Python"
    for name, notebook in executed.items():
        report = text_of(notebook, "acteach-environment")
        assert report.startswith("This is not the pinned environment"), f"{name}: {report}"
        assert re.search(rf"^  Python +{re.escape(FRESH_VERSION)} ", report, re.M), f"{name}: {report}"

    # A regular install, package data included, not this working tree on the path.
    check = ("import acteach, acteach.store as s; print(acteach.__file__); "
             "print(len(s.stored_files()) == len(s.index()['runs']) > 0)")
    where, data = run([str(runtime.python), "-c", check], cwd=runtime.root / "content").stdout.split()
    assert Path(where).is_relative_to(runtime.root / "venv") and data == "True", "the stored results are not installed"


TRAINING_CHECK = """
from acteach import provenance, run
from acteach.experiments import get_spec
results = [run(get_spec(tag, quick=True), [0, 1], progress=False) for tag in ("BMCSP-A", "OSPL-A")]
print(provenance.compare_hashes(results).text())
"""


def test_training_runs_on_the_newest_versions(runtime):
    """(After the notebooks, which installed acteach.) The quick versions of a batch and an online experiment train
    in the fresh runtime's workers; their comparison with the book's hashes goes to the log."""
    env = runtime.kernel_environment(runtime.source)
    env["ACTEACH_REPLAY"] = "0"
    done = run([str(runtime.python), "-c", TRAINING_CHECK], cwd=runtime.root / "content", env=env)
    assert "4 runs of 2 experiments" in done.stdout or "of 4 runs" in done.stdout, done.stdout
    print("\nfresh runtime, training: " + done.stdout, end="")

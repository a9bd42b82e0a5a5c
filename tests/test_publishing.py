"""What students and the published book rely on besides the code: the notebooks' generated first cells, the
packaging, the Binder environment, the project files and the GitHub workflow.

The workflow cannot run here; ``actionlint`` checks it when it is installed
(``go install github.com/rhysd/actionlint/cmd/actionlint@latest``), and a structural check always runs.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import nbformat
import pytest
import yaml
from packaging.licenses import canonicalize_license_expression
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))

import execute_notebooks  # noqa: E402

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
LOCK = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", (REPO / "constraints.txt").read_text(encoding="utf-8"), re.M))
WORKFLOWS = sorted((REPO / ".github" / "workflows").glob("*.yml"))
NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))

CURRENT_ACTIONS = {"actions/checkout": "v7", "actions/setup-python": "v7", "actions/cache": "v6",
                   "actions/upload-artifact": "v7", "actions/download-artifact": "v8",
                   "actions/upload-pages-artifact": "v5", "actions/deploy-pages": "v5"}
"""The current major version of each action the workflow may use (all on GitHub's Node 24 runtime)."""


def locked(name: str) -> str:
    normalised = {re.sub(r"[-_.]+", "-", key).lower(): value for key, value in LOCK.items()}
    return normalised[re.sub(r"[-_.]+", "-", name).lower()]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_every_notebook_starts_with_the_generated_cells_of_the_repository_setting(path):
    notebook = nbformat.read(path, as_version=4)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    install = code[0].source
    ref = re.search(r'"ACTEACH_INSTALL_SOURCE",\s+"git\+[^"@]+@([^"]+)"', install)
    assert ref, f"{path.name}: the first code cell is not the install cell; run scripts/execute_notebooks.py"
    branch = yaml.safe_load((REPO / "_config.yml").read_text(encoding="utf-8"))["repository"]["branch"]
    assert ref.group(1) == branch or re.fullmatch(r"[0-9a-f]{40}", ref.group(1)), (
        f"{path.name} installs from {ref.group(1)}, not the branch the launch buttons open ({branch}) or a commit")
    expected = execute_notebooks.stamped_cells(ref.group(1))
    for cell, wanted in zip(code, expected):
        assert (cell.source, cell.metadata.get("tags")) == (wanted.source, wanted.metadata["tags"]), (
            f"{path.name}: cell {wanted.id} differs from what the repository setting gives; "
            "run scripts/execute_notebooks.py --stamp-only")
    assert sum(execute_notebooks.is_stamped(cell) for cell in notebook.cells) == len(expected)


def test_a_source_the_published_notebooks_could_not_install_is_named(tmp_path):
    git = ["git", "-C", str(tmp_path), "-c", "user.name=acteach", "-c", "user.email=acteach@localhost"]
    for command in (["init", "-q", "-b", "main"], ["commit", "-q", "--allow-empty", "--no-gpg-sign", "-m", "first"]):
        subprocess.run([*git, *command], check=True)
    url = f"file://{tmp_path}"
    assert execute_notebooks.source_problem(url, "main", url) is None
    assert execute_notebooks.source_problem(url, "v9.9.9") == (
        f"{url} has no branch or tag v9.9.9: the install cells, which install from it, would fail")
    assert execute_notebooks.source_problem(url, "main", "https://github.com/someone/else").startswith(
        f"_config.yml's repository.url is {url}, but the book is published from https://github.com/someone/else")
    assert execute_notebooks.source_problem(f"file://{tmp_path / 'missing'}", "main").startswith(
        f"file://{tmp_path / 'missing'} cannot be read")


def test_stamping_twice_changes_nothing():
    notebook = nbformat.read(NOTEBOOKS[0], as_version=4)
    execute_notebooks.stamp(notebook)
    once = nbformat.writes(notebook)
    execute_notebooks.stamp(notebook)
    assert nbformat.writes(notebook) == once


def test_the_install_cell_does_nothing_where_acteach_is_installed():
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        exec(execute_notebooks.stamped_cells()[0].source, {})
    assert printed.getvalue() == ""


def test_on_an_unsupported_python_the_install_cell_names_the_supported_ones(tmp_path):
    python = shutil.which("python3.10")
    if python is None:
        pytest.skip("no Python 3.10 here to play an unsupported version")
    completed = subprocess.run([python, "-c", execute_notebooks.stamped_cells()[0].source], cwd=tmp_path,
                               env=dict(os.environ, PYENV_VERSION="3.10.13"), capture_output=True, text=True)
    assert completed.returncode == 1
    assert ("SetupError: acteach supports Python 3.11 to 3.13; this kernel runs Python 3.10"
            in completed.stderr.splitlines()[-1])


def test_the_package_supports_python_3_11_to_3_13_with_ranges_and_ships_its_data():
    project = PYPROJECT["project"]
    assert execute_notebooks.supported_pythons() == ["3.11", "3.12", "3.13"]
    for line in project["dependencies"]:
        requirement = Requirement(line)
        assert not any(spec.operator == "==" for spec in requirement.specifier), f"{line}: a pin, not a range"
        assert requirement.specifier.contains(locked(requirement.name)), f"{line} excludes the locked version"
    assert "data/**/*" in PYPROJECT["tool"]["setuptools"]["package-data"]["acteach"]
    assert project["optional-dependencies"]["ray"] and locked("ray")


def test_the_license_is_a_valid_spdx_expression_with_its_file():
    assert canonicalize_license_expression(PYPROJECT["project"]["license"]) == "MIT AND CC-BY-4.0"
    for name in PYPROJECT["project"]["license-files"]:
        assert (REPO / name).is_file()
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert "MIT License" in text and "Creative Commons Attribution 4.0" in text


def test_binder_installs_the_locked_versions():
    pins = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", (REPO / "binder" / "requirements.txt").read_text(), re.M))
    assert pins, "binder/requirements.txt pins nothing"
    for name, version in pins.items():
        assert version.split("+")[0] == locked(name), f"binder pins {name}=={version}, the lock {locked(name)}"
    runtime = (REPO / "binder" / "runtime.txt").read_text().strip()
    assert runtime == "python-3.11"
    assert os.access(REPO / "binder" / "postBuild", os.X_OK)


def test_the_citation_names_this_version_and_the_essay():
    citation = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert citation["version"] == PYPROJECT["project"]["version"]
    essay = citation["references"][0]
    bib = (REPO / "book" / "references.bib").read_text(encoding="utf-8")
    entry = bib[bib.index("redleader962_2019_a2c"):].split("\n}", 1)[0]
    assert f"{{{essay['title']}}}" in entry and str(essay["year"]) in entry and essay["url"] in entry


def test_dark_mode_follows_the_readers_system():
    config = yaml.safe_load((REPO / "_config.yml").read_text(encoding="utf-8"))
    assert config["sphinx"]["config"]["html_context"]["default_mode"] == "auto"
    assert re.fullmatch(r"https://github\.com/[\w.-]+/[\w.-]+", config["repository"]["url"])


@pytest.mark.parametrize("path", WORKFLOWS, ids=lambda path: path.name)
def test_workflow_uses_current_actions_and_time_limits(path):
    workflow = yaml.safe_load(path.read_text(encoding="utf-8"))
    for name, job in workflow["jobs"].items():
        assert isinstance(job.get("timeout-minutes"), int), f"job {name} has no timeout-minutes"
        for step in job["steps"]:
            if "uses" in step:
                action, _, version = step["uses"].partition("@")
                assert CURRENT_ACTIONS.get(action) == version, f"job {name}: {step['uses']}, current is " \
                                                               f"{action}@{CURRENT_ACTIONS.get(action)}"


def test_workflow_passes_actionlint():
    found = shutil.which("actionlint") or next(
        (str(path) for path in [Path(os.environ.get("GOPATH", Path.home() / "go")) / "bin" / "actionlint"]
         if path.exists()), None)
    if found is None:
        pytest.skip("actionlint is not installed (go install github.com/rhysd/actionlint/cmd/actionlint@latest)")
    completed = subprocess.run([found, *map(str, WORKFLOWS)], cwd=REPO, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr


def test_requires_python_admits_the_lock_python():
    assert "3.11.7" in SpecifierSet(PYPROJECT["project"]["requires-python"])


OLDEST_PYTHON_311 = "3.11.2"
"""The oldest Python 3.11 a supported system ships: Debian 12's ``python3.11``."""


def test_every_locked_version_installs_on_the_oldest_python_311():
    from importlib import metadata

    refused, absent = [], []
    for name, version in LOCK.items():
        try:
            distribution = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            absent.append(name)
            continue
        assert distribution.version == version, (
            f"{name} {distribution.version} is installed, the lock pins {version}: bash scripts/setup.sh")
        requires = distribution.metadata.get("Requires-Python")
        if requires and not SpecifierSet(requires).contains(OLDEST_PYTHON_311):
            refused.append(f"{name}=={version} (Requires-Python {requires})")
    assert not refused, f"the lock cannot install on Python {OLDEST_PYTHON_311}: {', '.join(refused)}"
    assert set(absent) <= {"stable_baselines3", "stable-baselines3"}, f"not installed: {absent}"

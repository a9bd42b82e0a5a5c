"""acteach's own errors: one base class, and the command line's one-line messages."""

import inspect
from pathlib import Path

import pytest

import acteach
from acteach.cli import main
from acteach.errors import ActeachError, SpecError, UnknownExperimentError
from acteach.experiments import get_spec

MODULES = sorted(path.stem for path in Path(acteach.__file__).parent.glob("*.py"))


def test_every_error_class_of_the_package_is_an_acteach_error():
    classes = {cls for module in MODULES if module != "__main__"
               for _, cls in inspect.getmembers(__import__(f"acteach.{module}", fromlist=["x"]), inspect.isclass)
               if issubclass(cls, Exception) and cls.__module__.startswith("acteach")}
    assert {cls.__name__ for cls in classes} >= {"ClusterError", "StoreError", "OriginalDataError", "MissingRunsError",
                                                 "SpecError", "UnknownExperimentError"}
    assert all(issubclass(cls, ActeachError) for cls in classes), classes


def test_bad_specs_and_tags_keep_their_builtin_kinds_and_read_as_sentences():
    with pytest.raises(SpecError, match="gamma must be in"):
        get_spec("OSPL-A").replace(gamma=2.0)
    assert issubclass(SpecError, ValueError) and issubclass(UnknownExperimentError, KeyError)
    with pytest.raises(UnknownExperimentError) as raised:
        get_spec("NOPE")
    assert str(raised.value).startswith("unknown experiment tag 'NOPE'; valid tags: BMCSP-A")


def test_an_acteach_error_ends_the_command_in_one_line(capsys, monkeypatch):
    def fails(*args, **kwargs):
        raise ActeachError("the cache is read-only")
    monkeypatch.setattr(acteach.runner, "run_many", fails)
    assert main(["run", "OSPL-A", "--seeds", "0"]) == 2
    assert capsys.readouterr().err == "acteach: error: the cache is read-only\n"


def test_an_interrupted_command_says_what_it_kept(capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(acteach.runner, "run_many", interrupted)
    assert main(["run", "OSPL-A", "--seeds", "0"]) == 130
    assert capsys.readouterr().err.splitlines() == [
        "acteach: interrupted; every run that had finished is in the results cache, and the same command trains the "
        "rest"]


def test_a_bad_sweep_is_one_line(capsys):
    assert main(["sweep", "OSPL-A", "quirks.terminall=done"]) == 2
    assert capsys.readouterr().err.startswith("acteach: error: unknown field 'quirks.terminall'")

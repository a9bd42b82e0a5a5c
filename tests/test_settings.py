"""The package's settings (acteach.settings): one variable each, and the command line's flags that set them."""

import os
from pathlib import Path

import pytest

import acteach
from acteach import settings
from acteach.cli import main


def test_each_setting_reads_its_variable(monkeypatch, tmp_path):
    for name in (settings.QUICK, settings.CACHE, settings.REPLAY, settings.PROGRESS, settings.RAY_ADDRESS,
                 "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(Path, "home", lambda: tmp_path)
    assert (settings.quick(), settings.replay(), settings.progress(), settings.ray_address()) == (
        False, False, None, None)
    assert settings.cache_dir() == tmp_path / ".cache" / "acteach"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert settings.cache_dir() == tmp_path / "xdg" / "acteach"
    for name, value in ((settings.QUICK, "1"), (settings.CACHE, str(tmp_path / "c")), (settings.REPLAY, "1"),
                        (settings.PROGRESS, "0"), (settings.RAY_ADDRESS, "head:6379")):
        monkeypatch.setenv(name, value)
    assert (settings.quick(), settings.cache_dir(), settings.replay(), settings.progress(), settings.ray_address()) == (
        True, tmp_path / "c", True, False, "head:6379")
    monkeypatch.setenv(settings.REPLAY, "0")
    monkeypatch.setenv(settings.QUICK, "yes")  # only 1 means quick
    assert not settings.replay() and not settings.quick()


@pytest.mark.parametrize("command", [["run", "OSPL-A"], ["sweep", "OSPL-A", "gamma=0.9,0.99", "--list"]])
def test_the_command_lines_flags_set_the_settings_its_workers_inherit(command, monkeypatch, tmp_path):
    names = (settings.QUICK, settings.CACHE, settings.REPLAY, settings.PROGRESS, settings.RAY_ADDRESS)
    for name in names:
        monkeypatch.delenv(name, raising=False)
    seen = {}
    monkeypatch.setattr(acteach.runner, "run_many", lambda *args, **kwargs: seen.update(
        quick=settings.quick(), cache=settings.cache_dir(), replay=settings.replay(), progress=settings.progress(),
        ray=settings.ray_address()) or {})
    flags = ["--seeds", "0", "--quick", "--replay", "--no-progress", "--cache", str(tmp_path), "--ray", "head:1"]
    assert main([*command, *flags]) == 0
    expected = dict(quick=True, cache=tmp_path, replay=True, progress=False, ray="head:1")
    assert seen == ({} if "--list" in command else expected)  # a sweep's list trains nothing
    assert not any(name in os.environ for name in names), "the command's settings outlived it"


def test_settings_are_overridden_for_a_block_only(monkeypatch):
    monkeypatch.setenv(settings.QUICK, "0")
    monkeypatch.delenv(settings.REPLAY, raising=False)
    with settings.overridden({settings.QUICK: "1", settings.REPLAY: "1", settings.CACHE: None}):
        assert settings.quick() and settings.replay()
    assert not settings.quick() and not settings.replay() and settings.REPLAY not in os.environ

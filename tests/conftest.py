import pytest
import torch


@pytest.fixture(autouse=True)
def _single_thread():
    torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _train_rather_than_replay(monkeypatch):
    """Unit tests train what they run; the notebooks under nbval replay the book's stored results (conftest.py at
    the root), and a test that means to replay says so."""
    monkeypatch.setenv("ACTEACH_REPLAY", "0")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh, empty results cache for one test, and the command line's full specs (no ACTEACH_QUICK)."""
    directory = tmp_path / "cache"
    monkeypatch.setenv("ACTEACH_CACHE", str(directory))
    monkeypatch.delenv("ACTEACH_QUICK", raising=False)
    return directory

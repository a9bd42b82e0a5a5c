import os

import pytest
import torch

# Progress bars are for people; the suite compares outputs and reads logs.
os.environ.setdefault("ACTEACH_PROGRESS", "0")


@pytest.fixture(autouse=True)
def _single_thread():
    torch.set_num_threads(1)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh, empty results cache for one test."""
    directory = tmp_path / "cache"
    monkeypatch.setenv("ACTEACH_CACHE", str(directory))
    return directory

"""Pinning the CPU math path, so that a run gives the same bits on any x86-64 CPU.

MKL and ATen pick their kernels from the CPU's instruction set; AVX-512 and AVX2 kernels sum in different
orders, and after a few hundred updates two such runs no longer resemble each other. With MKL's conditional
numerical reproducibility mode set to AVX2 and ATen's dispatch capped at AVX2, a machine with AVX-512 computes
what an AVX2-only machine computes. The variables must be set before torch initialises, so the runner starts
its workers with them, and importing :mod:`acteach` before torch sets them for the importing process too.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

PINNED_ENVIRONMENT = {
    "MKL_CBWR": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
"""The environment of every training worker."""


def pin_this_process() -> None:
    """Set the pinning variables for this process unless the user set them (effective only before torch loads)."""
    for name in ("MKL_CBWR", "ATEN_CPU_CAPABILITY"):
        os.environ.setdefault(name, PINNED_ENVIRONMENT[name])


@contextlib.contextmanager
def pinned_environment() -> Iterator[None]:
    """Within the block, processes started from here inherit :data:`PINNED_ENVIRONMENT`."""
    saved = {name: os.environ.get(name) for name in PINNED_ENVIRONMENT}
    os.environ.update(PINNED_ENVIRONMENT)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def is_pinned() -> bool:
    """True when this process's torch computes on the pinned path."""
    import torch

    return (os.environ.get("MKL_CBWR") == PINNED_ENVIRONMENT["MKL_CBWR"]
            and torch.backends.cpu.get_cpu_capability() in ("AVX2", "DEFAULT"))


def check_pinned() -> None:
    """Raise if this process does not compute on the pinned path (a worker started without the variables)."""
    if not is_pinned():
        import torch

        raise RuntimeError("torch is not on the pinned CPU path (MKL_CBWR="
                           f"{os.environ.get('MKL_CBWR')!r}, capability {torch.backends.cpu.get_cpu_capability()}); "
                           "set MKL_CBWR=AVX2 and ATEN_CPU_CAPABILITY=avx2 before torch is imported")

"""The CPU math path: the kernels a run is computed with, fixed so that Intel and AMD CPUs
compute the same bits.

A floating-point sum depends on its order, and the libraries under torch and numpy choose
their kernels, and with them the order, at run time from the CPU they find. Left alone,
an AMD and an Intel machine, or an AVX-512 and an AVX2 one, round some sums differently,
and a few hundred updates later the same spec and seed are two different runs. The pinned
path fixes every choice to code that all x86-64 CPUs with AVX2 and FMA run alike:

* **Matrix products** go through numpy's OpenBLAS held to its Haswell kernels (AVX2
  and FMA), one thread (:mod:`acteach.matmul`). torch's MKL is no use here: on AMD CPUs
  it takes its own code path whatever ``MKL_CBWR=AVX2`` asks. What torch still multiplies
  through MKL (the readable agent's ``torch.nn`` layers) runs on MKL's ``COMPATIBLE``
  branch, the one MKL documents for equal results on Intel and compatible CPUs.
* **Elementwise kernels**: ATen's dispatch is capped at AVX2, and numpy's at x86-64-v3
  (AVX2, FMA), so an AVX-512 CPU runs the code an AVX2-only CPU runs.
* **Threads**: one per process in every library; the runner starts one worker per core.

Each variable must be set before its library loads, so the runner starts its workers with
them, and importing acteach before torch and numpy sets them for the importing process.
What counts is what the libraries report, not the variables: :func:`math_path` asks them,
and a worker refuses to train on anything else.

The path exists on Linux x86-64 CPUs with AVX2 and FMA (Intel since Haswell, 2013;
AMD since Zen, 2017). Elsewhere nothing is pinned: a run is still determined by its spec
and seed, but its bits may not be the book's.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import platform
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

THREADS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
PINNED_ENVIRONMENT = {
    "OPENBLAS_CORETYPE": "Haswell",
    "MKL_CBWR": "COMPATIBLE",
    "ATEN_CPU_CAPABILITY": "avx2",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy 2.3 and later
    **THREADS,
}
"""The environment of every training worker on a CPU that has the pinned path."""

PINNED_PATH = {"aten": "AVX2", "blas": "OpenBLAS Haswell, 1 thread", "mkl": "COMPATIBLE",
               "numpy_simd": "without AVX-512"}
"""What the libraries report on the pinned path (:func:`math_path`)."""

CPUINFO = Path("/proc/cpuinfo")

NUMPY_AVX512_BEFORE_2_3 = ("AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX "
                           "AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR")
"""numpy's AVX-512 targets as numpy named them before 2.3 (Colab's numpy, for one):
a name a numpy does not know only draws a warning, and the ones it knows are what must be
switched off."""


@functools.cache
def has_pinned_path() -> bool:
    """Whether this CPU can run the pinned path: Linux on x86-64 with AVX2 and FMA."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        return False
    try:
        flags = next(line for line in CPUINFO.read_text().splitlines()
                     if line.startswith("flags"))
    except (OSError, StopIteration):
        return False
    return {"avx2", "fma"} <= set(flags.partition(":")[2].split())


def worker_environment() -> dict[str, str]:
    """The variables a training worker starts with here: the pinned path where the CPU has
    it, one thread always."""
    if not has_pinned_path():
        return dict(THREADS)
    environment = dict(PINNED_ENVIRONMENT)
    if _numpy_version() < (2, 3):
        environment["NPY_DISABLE_CPU_FEATURES"] = NUMPY_AVX512_BEFORE_2_3
    return environment


def _numpy_version() -> tuple[int, int]:
    """numpy's version, read without importing numpy (its variables must be set first)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = version("numpy").split(".")[:2]
        return int(major), int(minor)
    except (PackageNotFoundError, ValueError):
        return (0, 0)


def pin_this_process() -> None:
    """Set the pinning variables for this process unless the user set them (effective only
    before the libraries load: import acteach first)."""
    for name, value in worker_environment().items():
        os.environ.setdefault(name, value)


def pinned_environment() -> contextlib.AbstractContextManager[None]:
    """Within the block, processes started from here inherit
    :func:`worker_environment`."""
    return environment_set(worker_environment())


@contextlib.contextmanager
def environment_set(values: dict[str, str]) -> Iterator[None]:
    """Within the block, the environment variables ``values`` set, for this process and
    those it starts; afterwards, each as it was (unset if it was)."""
    saved = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def set_training_threads() -> None:
    """What training sets in torch, for the whole process, before it trains: one thread
    (one worker per core does the rest), and numbers below 1e-38 flushed to zero, as
    TensorFlow's CPU kernels do. Those numbers (a saturated tanh's gradient, squared by
    Adam) are up to a hundred times slower to compute with, and the flag is the same on
    any x86-64."""
    import torch

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)


def math_path() -> dict[str, str]:
    """What this process's libraries report they compute with: ATen's instruction set,
    numpy's BLAS with its kernel set and threads, MKL's reproducibility branch (``"none"``
    without MKL) and whether numpy uses AVX-512."""
    import torch

    return {"aten": torch.backends.cpu.get_cpu_capability(), "blas": _numpy_blas(),
            "mkl": _mkl_branch(), "numpy_simd": _numpy_simd()}


def is_pinned() -> bool:
    """True when this process computes on the pinned path."""
    return math_path() == PINNED_PATH


def check_pinned() -> None:
    """Raise unless this process computes on the pinned path, on a CPU that has one
    (a worker started without the variables, or a process that loaded torch or numpy
    before acteach)."""
    if not has_pinned_path():
        return
    here = math_path()
    wrong = [f"{name} {here[name]} (pinned: {PINNED_PATH[name]})"
             for name in PINNED_PATH if here[name] != PINNED_PATH[name]]
    if wrong:
        raise RuntimeError(f"not on the pinned CPU math path: {'; '.join(wrong)}; "
                           "start the process with acteach.cpu.PINNED_ENVIRONMENT set, "
                           "or import acteach before torch and numpy")


def _numpy_blas() -> str:
    """numpy's OpenBLAS as it reports itself: its kernel set and thread count."""
    library = _openblas()
    if library is None:
        return "not OpenBLAS"
    prefix, suffix = _openblas_naming(library)
    corename = getattr(library, f"{prefix}openblas_get_corename{suffix}")
    corename.restype = ctypes.c_char_p
    threads = getattr(library, f"{prefix}openblas_get_num_threads{suffix}")()
    return f"OpenBLAS {corename().decode()}, {threads} thread{'s' * (threads != 1)}"


@functools.cache
def _openblas() -> ctypes.CDLL | None:
    """The OpenBLAS library numpy loaded (the one its wheels bundle), or None."""
    import numpy

    folder = Path(numpy.__file__).resolve().parent.parent / "numpy.libs"
    for path in sorted(folder.glob("*openblas*")):
        # already loaded by numpy: this returns the same library
        library = ctypes.CDLL(str(path))
        if _openblas_naming(library) is not None:
            return library
    return None


def _openblas_naming(library: ctypes.CDLL) -> tuple[str, str] | None:
    """The prefix and suffix of the library's exported names (scipy-openblas
    renames them)."""
    for prefix, suffix in (("scipy_", "64_"), ("scipy_", ""), ("", "64_"), ("", "")):
        if hasattr(library, f"{prefix}openblas_get_corename{suffix}"):
            return prefix, suffix
    return None


@functools.cache
def _mkl_branch() -> str:
    """MKL's reproducibility branch as MKL itself reports it in its verbose log (it falls
    back to AUTO where it does not support the branch asked for), or ``"none"`` where
    torch has no MKL."""
    import torch

    if not torch.backends.mkl.is_available():
        return "none"
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 1)  # MKL writes its log to the C-level standard output
        try:
            with torch.backends.mkl.verbose(torch.backends.mkl.VERBOSE_ON):
                torch.bmm(torch.ones(2, 8, 8), torch.ones(2, 8, 8))
            libc.fflush(None)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        log.seek(0)
        words = log.read().decode(errors="replace").split()
    return next((word.removeprefix("CNR:").split(",")[0] for word in words
                 if word.startswith("CNR:")), "unknown")


def _numpy_simd() -> str:
    """Whether numpy dispatches to any of its AVX-512 targets here (``X86_V4`` and beyond,
    or ``AVX512*`` before numpy 2.3)."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as umath
    enabled = [target for target in umath.__cpu_dispatch__
               if umath.__cpu_features__.get(target)]
    wide = [target for target in enabled if target.startswith(("AVX512", "X86_V4"))]
    return "with AVX-512" if wide else "without AVX-512"

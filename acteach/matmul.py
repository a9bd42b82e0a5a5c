"""The engine's matrix products, computed in an order that does not depend on the CPU.

An entry of a matrix product is a sum of k terms, and the order of that sum decides
its last bits. BLAS libraries choose that order at run time from the CPU they find:
torch's MKL runs other kernels on AMD than on Intel, whatever its reproducibility
setting asks (see :mod:`acteach.cpu`). The engine therefore multiplies with numpy,
whose OpenBLAS the pinned environment holds to one kernel set, Haswell's (AVX2 and FMA):
every CPU the book's bits are promised on then runs the same instructions in the same
order, with the same blocking.

A product whose entries have one term each (k = 1: an outer product) has nothing to order;
it is computed as an elementwise product, which is faster here and rounds each entry once,
as any library would.
"""

from __future__ import annotations

import numpy as np
import torch


def matmul(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``a @ b`` over the last two axes, ``(..., m, k) @ (..., k, n)``; into ``out``."""
    if a.shape[-1] == 1:  # ATen broadcasts many times faster than numpy
        return torch.mul(torch.from_numpy(a), torch.from_numpy(b),
                         out=None if out is None else torch.from_numpy(out)).numpy()
    return np.matmul(a, b, out=out)

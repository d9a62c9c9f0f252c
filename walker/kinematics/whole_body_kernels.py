"""Compiled kernels of the measured kinematics' per-tick arithmetic (``walker.jit.kernel``).

Pinocchio computes the dynamics (the joint-space inertia matrix, gravity, the sole Jacobians)
and numpy's BLAS and LAPACK the products and the least-norm solve of
``MeasuredKinematics.contact_inverse_dynamics``; the kernel here does the copying between them
that would otherwise cost several numpy calls a tick. Each operation is the one numpy performs,
in the same order, so the results are the same to the bit (the tests compare them with numpy's
and with the interpreted kernel):

- ``symmetric_from_upper`` is ``np.triu(m) + np.triu(m, 1).T``: the full matrix from the upper
  triangle Pinocchio's ``crba`` fills, each entry the sum with the zero that the other triangle
  contributes (so a ``-0.0`` becomes ``0.0`` as it does in numpy's sum).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.jit import kernel

__all__ = ["symmetric_from_upper"]


@kernel
def symmetric_from_upper(out: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
    """Writes into ``out`` (n, n) the symmetric matrix whose upper triangle (diagonal included)
    is ``upper``'s: ``np.triu(upper) + np.triu(upper, 1).T``, bit for bit."""
    n = upper.shape[0]
    for i in range(n):
        for j in range(i, n):
            value = upper[i, j]
            out[i, j] = value + 0.0  # triu(m) + 0 from the strict upper triangle's transpose
            if j > i:
                out[j, i] = 0.0 + value  # 0 from triu(m) + triu(m, 1).T's entry

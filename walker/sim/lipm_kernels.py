"""The reduced model's control period: the exact LIPM step, repeated over the physics steps.

Per plane the state [x, v] obeys ``[x, v]' = A [x, v] + B [p, a]`` (``LipmBackend``); over one
physics step the exact (zero-order hold) update is ``s <- s Ad^T + u Bd^T`` with the states and
inputs as rows (plane, 2). This kernel runs the control period's steps in one call, each
2-term product as OpenBLAS's matrix product (``gemm``) forms it (``fma(a1, b1, a0 * b0)``, see
``walker.control.fma_kernels``), so its floats are ``x @ ad_t + u @ bd_t``'s bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.control.fma_kernels import fma
from walker.jit import kernel

__all__ = ["lipm_steps"]


@kernel
def lipm_steps(
    x: NDArray[np.float64],
    ad_t: NDArray[np.float64],
    bd_t: NDArray[np.float64],
    zmp: NDArray[np.float64],
    accel: NDArray[np.float64],
) -> bool:
    """Advance the state ``x`` (plane, [pos, vel]) in place over ``accel.shape[0]`` physics steps.

    Args:
        x: the state per plane [m, m/s], (2, 2), updated in place.
        ad_t, bd_t: the transposed exact state and input matrices, (2, 2) each.
        zmp: the ZMP held over the period per plane [m], (2,).
        accel: the push's acceleration F / m per step and plane [m/s^2], (steps, 2).

    Returns:
        Whether the state is still finite.
    """
    x0, v0, x1, v1 = x[0, 0], x[0, 1], x[1, 0], x[1, 1]
    a00, a01, a10, a11 = ad_t[0, 0], ad_t[0, 1], ad_t[1, 0], ad_t[1, 1]
    b00, b01, b10, b11 = bd_t[0, 0], bd_t[0, 1], bd_t[1, 0], bd_t[1, 1]
    p0, p1 = zmp[0], zmp[1]
    for k in range(accel.shape[0]):
        f0, f1 = accel[k, 0], accel[k, 1]
        # row i of s Ad^T + u Bd^T, column j: fma(s_i1, Ad^T_1j, s_i0 Ad^T_0j) + the input's
        n00 = fma(v0, a10, x0 * a00) + fma(f0, b10, p0 * b00)
        n01 = fma(v0, a11, x0 * a01) + fma(f0, b11, p0 * b01)
        n10 = fma(v1, a10, x1 * a00) + fma(f1, b10, p1 * b00)
        n11 = fma(v1, a11, x1 * a01) + fma(f1, b11, p1 * b01)
        x0, v0, x1, v1 = n00, n01, n10, n11
    x[0, 0], x[0, 1], x[1, 0], x[1, 1] = x0, v0, x1, v1
    return math.isfinite(x0) and math.isfinite(v0) and math.isfinite(x1) and math.isfinite(v1)

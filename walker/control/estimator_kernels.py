"""The estimator's steady-state tick: both planes' Kalman predict and correct with a fixed gain.

Once a filter's covariance has reached its fixed point (``DcmEstimator``), filterpy's
``predict_steadystate`` and ``update_steadystate`` compute only

    x = F x + B u;   x = x + K (z - H x)

with numpy's ``dot``. This kernel computes the same for both planes in one call, each 2-term
product as OpenBLAS's matrix-vector product forms it (``fma(a0, b0, a1 * b1)``, see
``walker.control.fma_kernels``), so its floats are filterpy's bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.control.fma_kernels import fma
from walker.jit import kernel

__all__ = ["STEADY_F", "STEADY_H", "STEADY_B", "STEADY_K", "steady_predict_correct"]

# The rows of the constant block ``m`` (5, 2, 2) the kernel reads: F, H, B (in column 0), and
# the two planes' gains K
STEADY_F, STEADY_H, STEADY_B, STEADY_K = 0, 1, 2, 3


@kernel
def steady_predict_correct(
    m: NDArray[np.float64],
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    com: NDArray[np.float64],
    dcm: NDArray[np.float64],
    est: NDArray[np.float64],
) -> None:
    """One steady-state tick of both planes' filters, in place.

    Args:
        m: the constants (5, 2, 2): F, H, B in column 0, the gains K of plane 0 and plane 1.
        x: the state (plane, [COM, DCM]) [m], updated in place.
        u: the input (the CMP) per plane [m], (2,).
        com, dcm: the measured COM and DCM per plane [m], (2,) each.
        est: the new state, written (plane, [COM, DCM]) [m].
    """
    for i in range(2):
        x0 = x[i, 0]
        x1 = x[i, 1]
        ui = u[i]
        # x = dot(F, x) + dot(B, u)
        p0 = fma(m[0, 0, 0], x0, m[0, 0, 1] * x1) + m[2, 0, 0] * ui
        p1 = fma(m[0, 1, 0], x0, m[0, 1, 1] * x1) + m[2, 1, 0] * ui
        # y = z - dot(H, x)
        y0 = com[i] - fma(m[1, 0, 0], p0, m[1, 0, 1] * p1)
        y1 = dcm[i] - fma(m[1, 1, 0], p0, m[1, 1, 1] * p1)
        # x = x + dot(K, y)
        k = 3 + i
        n0 = p0 + fma(m[k, 0, 0], y0, m[k, 0, 1] * y1)
        n1 = p1 + fma(m[k, 1, 0], y0, m[k, 1, 1] * y1)
        x[i, 0] = n0
        x[i, 1] = n1
        est[i, 0] = n0
        est[i, 1] = n1

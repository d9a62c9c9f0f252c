"""The DCM tracker's per-tick arithmetic: the LQR's ZMP demand, and the integrator and COM
command, one kernel each (the support polygon's clipping sits between them).

Each product is written as OpenBLAS forms it in the numpy it replaces (``walker.control.
fma_kernels``): the LQR's ``z @ K^T`` (a matrix-vector product, 3 terms) as
``fma(z2, k2, fma(z0, k0, z1 * k1))``, the command's ``Ad @ start`` (a matrix product) as
``fma(a_i1, s_1j, a_i0 * s_0j)``; sums, differences and scalings are single roundings either
way. So the floats are the numpy code's bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.control.fma_kernels import fma
from walker.jit import kernel

__all__ = ["lqr_demand", "integrate_and_command"]


@kernel
def lqr_demand(
    est: NDArray[np.float64],
    state: NDArray[np.float64],
    shift: NDArray[np.float64],
    integral: NDArray[np.float64],
    k: NDArray[np.float64],
    zmp_reference: NDArray[np.float64],
    feedback: bool,
    err: NDArray[np.float64],
    demand: NDArray[np.float64],
) -> None:
    """The tracking error and the LQR's ZMP demand of both planes.

    Args:
        est: the estimate (plane, [COM, DCM]) [m], (2, 2).
        state: the plan's (plane, [COM, DCM]) at this tick [m], (2, 2).
        shift: the momentum preview's shift of it [m], (2, 2) (zeros: none).
        integral: the integral of the DCM error per plane [m s], (2,).
        k: the LQR gain on [COM error, DCM error, integral], (3,).
        zmp_reference: the planned ZMP [m], (2,).
        feedback: whether the LQR acts (else the demand is the reference, plus 0).
        err: written: ``(est - state) - shift`` [m], (2, 2).
        demand: written: the reference plus the LQR's correction ``-K [err; integral]`` [m], (2,).
    """
    for i in range(2):
        e0 = (est[i, 0] - state[i, 0]) - shift[i, 0]
        e1 = (est[i, 1] - state[i, 1]) - shift[i, 1]
        err[i, 0] = e0
        err[i, 1] = e1
        correction = 0.0
        if feedback:
            correction = -fma(integral[i], k[2], fma(e0, k[0], e1 * k[1]))
        demand[i] = zmp_reference[i] + correction


@kernel
def integrate_and_command(
    err: NDArray[np.float64],
    integral: NDArray[np.float64],
    integrating: bool,
    dt: float,
    est: NDArray[np.float64],
    previous: NDArray[np.float64],
    has_previous: bool,
    sync: float,
    ad: NDArray[np.float64],
    bd: NDArray[np.float64],
    omega: float,
    desired: NDArray[np.float64],
    offset: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """Integrate the DCM error (if ``integrating``) and command the next [COM; DCM].

    Args:
        err: the tracking error (plane, [COM, DCM]) [m], (2, 2).
        integral: the DCM error's integral per plane [m s], (2,), updated in place.
        integrating: whether to add ``dt * err[:, 1]`` to it [s].
        est: the estimate (plane, [COM, DCM]) [m], (2, 2).
        previous: last tick's command (state, plane) [m], (2, 2), read if ``has_previous``.
        sync: the pull of the previous command toward the estimate (``command_sync``).
        ad, bd: the discrete LIPM (2, 2) and its input column (2, 1).
        omega: the LIPM's natural frequency [1/s].
        desired, offset: the desired ZMP and the ZMP offset [m], (2,) each: the CMP is their
            difference.
        out: written (4, 2): the command (state, plane) in rows 0-1 [m], the CMP in row 2 [m],
            the commanded COM velocity ``omega (DCM - COM)`` in row 3 [m/s].
    """
    if integrating:
        integral[0] = integral[0] + dt * err[0, 1]
        integral[1] = integral[1] + dt * err[1, 1]
    cmp0 = desired[0] - offset[0]
    cmp1 = desired[1] - offset[1]
    out[2, 0] = cmp0
    out[2, 1] = cmp1
    c0, d0, c1, d1 = est[0, 0], est[0, 1], est[1, 0], est[1, 1]
    if has_previous:
        sc0, sc1, sd0, sd1 = previous[0, 0], previous[0, 1], previous[1, 0], previous[1, 1]
    else:
        sc0, sc1, sd0, sd1 = c0, c1, d0, d1
    # start (state, plane): the previous command pulled toward the estimate
    s00 = sc0 + sync * (c0 - sc0)
    s01 = sc1 + sync * (c1 - sc1)
    s10 = sd0 + sync * (d0 - sd0)
    s11 = sd1 + sync * (d1 - sd1)
    # Ad @ start + Bd * cmp (the column times the row, one product per entry)
    n00 = fma(ad[0, 1], s10, ad[0, 0] * s00) + bd[0, 0] * cmp0
    n01 = fma(ad[0, 1], s11, ad[0, 0] * s01) + bd[0, 0] * cmp1
    n10 = fma(ad[1, 1], s10, ad[1, 0] * s00) + bd[1, 0] * cmp0
    n11 = fma(ad[1, 1], s11, ad[1, 0] * s01) + bd[1, 0] * cmp1
    out[0, 0] = n00
    out[0, 1] = n01
    out[1, 0] = n10
    out[1, 1] = n11
    out[3, 0] = omega * (n10 - n00)
    out[3, 1] = omega * (n11 - n01)

"""Compiled kernels of the measured kinematics' per-tick solves (``walker.jit.kernel``).

``MeasuredKinematics.sole_correction`` and ``contact_inverse_dynamics`` take a Pinocchio
Jacobian or two and then a handful of small products and one LAPACK solve; each kernel here is
all of that arithmetic after Pinocchio, in one call, the products and solves through
``walker.kinematics.lapack`` (the BLAS and LAPACK routines numpy calls, on the same
operands: numpy's floats to the bit; the tests compare each kernel with its interpreted self,
which makes numpy's calls, on many random operands of the real shapes).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.jit import kernel
from walker.kinematics.ik_kernels import leg_limits_hit, sole_error, symmetric_from_upper
from walker.kinematics.lapack import gemv_into, gram_into, least_norm_into, solve_into

__all__ = ["contact_torques", "sole_step"]


@kernel
def sole_step(
    error: NDArray[np.float64],
    target: NDArray[np.float64],
    position: NDArray[np.float64],
    rotation: NDArray[np.float64],
    frame_jacobian: NDArray[np.float64],
    leg: NDArray[np.intp],
    jacobian: NDArray[np.float64],
    normal: NDArray[np.float64],
    step: NDArray[np.float64],
    pivots: NDArray[np.int32],
    damping_squared: float,
    joints: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    held: NDArray[np.bool_],
) -> int:
    """``MeasuredKinematics.sole_correction``'s damped Gauss-Newton step on a sole's 6-D error,
    after Pinocchio's frame Jacobian: the error and the leg's columns (``sole_error``'s
    arguments, into ``error`` and ``jacobian``, (6, n) Fortran-ordered), then ``step`` (n) the
    solution of ``(J^T J + damping_squared I) step = J^T error``, ``normal`` (n, n) its scratch,
    and the first round of the active set (``leg_limits_hit``, ``held`` cleared first) for
    ``joints`` within ``lower``/``upper`` when ``lower`` is not empty.

    Returns 0 (the step is final), 1 (the step takes a joint past a limit: ``held`` marks
    which, and the caller solves again) or -1 (singular normal equations)."""
    sole_error(error, target, position, rotation, frame_jacobian, leg, jacobian)
    n = leg.size
    gram_into(jacobian, normal)
    for i in range(n):
        normal[i, i] += damping_squared
    gemv_into(True, jacobian, error, step)
    if solve_into(normal, step, pivots) != 0:
        return -1
    if lower.size == 0:
        return 0
    for i in range(n):
        held[i] = False
    return 1 if leg_limits_hit(joints, leg, step, lower, upper, held) else 0


@kernel
def contact_torques(
    upper: NDArray[np.float64],
    mass: NDArray[np.float64],
    acceleration: NDArray[np.float64],
    gravity: NDArray[np.float64],
    generalized: NDArray[np.float64],
    first_jacobian: NDArray[np.float64],
    second_jacobian: NDArray[np.float64],
    first_wrench: NDArray[np.float64],
    second_wrench: NDArray[np.float64],
    stacked: NDArray[np.float64],
    planned: NDArray[np.float64],
    base: NDArray[np.float64],
    factor: NDArray[np.float64],
    work: NDArray[np.float64],
    singular: NDArray[np.float64],
    rank: NDArray[np.int32],
    rcond: float,
    reaction: NDArray[np.float64],
) -> int:
    """``MeasuredKinematics.contact_inverse_dynamics`` after Pinocchio: ``generalized`` (nv)
    becomes ``M a + g - J^T f``, ``M`` the symmetric matrix of crba's ``upper`` triangle (into
    ``mass``, (nv, nv) C-ordered), for the k soles of the stacked ``stacked`` (6 k, nv)
    C-ordered Jacobian (rows: ``first_jacobian``, then ``second_jacobian``; (6, nv) each, the
    unused ones any of that shape) and the ``planned`` wrenches (6 k: ``first_wrench``, then
    ``second_wrench``) corrected by the least-norm change that makes the base rows hold:
    ``f = planned + lstsq(J_b^T, (M a + g)_b - J_b^T planned)``, ``J_b^T`` the (6, 6 k) base
    block (into ``base``, C-ordered as numpy's dot copies it, and ``factor``, Fortran-ordered,
    its LAPACK copy), ``work`` (6 k) the right-hand side and answer, ``singular`` and ``rank``
    ``dgelsd``'s, ``reaction`` (nv) ``J^T f``. Each product as numpy forms it on the arrays
    the Python held (``dgemv``, transposed for a C-ordered matrix). Returns 0, or ``dgelsd``'s
    nonzero ``info``."""
    nv = mass.shape[0]
    symmetric_from_upper(mass, upper)
    gemv_into(True, mass.T, acceleration, generalized)  # M a, M C-ordered
    for i in range(nv):
        generalized[i] += gravity[i]
    rows = planned.size
    if rows == 0:
        return 0
    for row in range(rows // 6):
        jacobian = first_jacobian if row == 0 else second_jacobian
        wrench = first_wrench if row == 0 else second_wrench
        for i in range(6):
            planned[6 * row + i] = wrench[i]
            for j in range(nv):
                stacked[6 * row + i, j] = jacobian[i, j]
    for i in range(6):
        for r in range(rows):
            base[i, r] = stacked[r, i]
            factor[i, r] = stacked[r, i]
    residual = work[:6]
    for r in range(6, rows):  # dgelsd's room for the answer (not read)
        work[r] = 0.0
    gemv_into(True, base.T, planned, residual)  # J_b^T planned, on numpy's C copy
    for i in range(6):
        residual[i] = generalized[i] - residual[i]
    info = least_norm_into(factor, work, singular, rank, rcond)
    if info != 0:
        return info
    for r in range(rows):
        planned[r] += work[r]
    gemv_into(False, stacked.T, planned, reaction)  # J^T f, J C-ordered: its transpose Fortran's
    for i in range(nv):
        generalized[i] -= reaction[i]
    return 0

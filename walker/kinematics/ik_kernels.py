"""Compiled kernels of the IK's per-tick step (``walker.jit.kernel``).

Pinocchio computes the kinematics (placements, joint Jacobians, the COM and its Jacobian) and the
rotation logarithms; these kernels do the arithmetic on its arrays that would cost a numpy call
per 3-vector: the position and posture rows of the stacked task error, the stacked Jacobian
built from the joint Jacobians, and the clamping to the joint limits. Each operation is the one
Pinocchio or numpy performs, in the same order, so the results are the same to the bit (the
tests compare them with Pinocchio's and with the interpreted kernels). A frame's Jacobian in
world-aligned axes at the frame's origin is Pinocchio's ``getFrameJacobian(LOCAL_WORLD_ALIGNED)``
(``translateJointJacobian``): on the columns of the joints that support the frame, the joint
Jacobian's linear rows less ``p x omega``; zero elsewhere.

``log3`` stays Pinocchio's: a port of ``pinocchio::log3`` in the same operations differs from
the wheel's in the last bit on about one rotation in a hundred of small angle (the angle is
``acos`` of the trace, whose rounding the compiled Eigen sums its own way). The products BLAS
and LAPACK compute (``J^T J``, the Cholesky solve, a target rotation times a measured one) stay
in numpy and scipy outside the kernels, as a loop would sum in another order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.jit import kernel

__all__ = ["clip_joints", "stack_jacobian", "track_error"]


@kernel
def track_error(
    error: NDArray[np.float64],
    com_now: NDArray[np.float64],
    com: NDArray[np.float64],
    left_now: NDArray[np.float64],
    left: NDArray[np.float64],
    right_now: NDArray[np.float64],
    right: NDArray[np.float64],
    q: NDArray[np.float64],
    posture_q: NDArray[np.intp],
    posture_home: NDArray[np.float64],
    posture_weight: float,
) -> None:
    """The position rows of the IK's stacked error (COM 0-2, left sole 3-5, right sole 9-11:
    target less current) and its posture rows, ``(home - q[posture_q]) * posture_weight`` from
    row 18, into ``error``. The rotation rows are Pinocchio's ``log3``, which the caller fills.
    """
    for i in range(3):
        error[i] = com[i] - com_now[i]
        error[3 + i] = left[i] - left_now[i]
        error[9 + i] = right[i] - right_now[i]
    for k in range(posture_q.size):
        error[18 + k] = (posture_home[k] - q[posture_q[k]]) * posture_weight


@kernel
def stack_jacobian(
    jac: NDArray[np.float64],
    com_jacobian: NDArray[np.float64],
    joint_jacobians: NDArray[np.float64],
    left_position: NDArray[np.float64],
    right_position: NDArray[np.float64],
    columns: NDArray[np.bool_],
    yielding: int,
    yield_weight: float,
    error: NDArray[np.float64],
    weighted_error: NDArray[np.float64],
) -> None:
    """The task rows of the IK's stacked Jacobian from Pinocchio's joint Jacobians (``data.J``,
    world frame) and the COM Jacobian: rows 0-2 the COM's, 3-8 the left sole's and 9-14 the
    right sole's 6-D Jacobians in world-aligned axes at the sole origins (``left_position``,
    ``right_position``), 15-17 the torso's angular rows. ``columns`` (3, nv) says which columns
    support the left sole, the right sole and the torso (zero elsewhere).

    With ``yielding`` 0 or 1 that sole's six rows, and its rows of ``error`` in
    ``weighted_error`` (a copy of ``error`` otherwise), are multiplied by ``yield_weight``.
    """
    nv = jac.shape[1]
    for j in range(nv):
        for i in range(3):
            jac[i, j] = com_jacobian[i, j]
        wx, wy, wz = joint_jacobians[3, j], joint_jacobians[4, j], joint_jacobians[5, j]
        for foot in range(2):
            row = 3 + 6 * foot
            if columns[foot, j]:
                p = left_position if foot == 0 else right_position
                # v - p x omega (Pinocchio's translateJointJacobian)
                jac[row, j] = joint_jacobians[0, j] - (p[1] * wz - p[2] * wy)
                jac[row + 1, j] = joint_jacobians[1, j] - (p[2] * wx - p[0] * wz)
                jac[row + 2, j] = joint_jacobians[2, j] - (p[0] * wy - p[1] * wx)
                jac[row + 3, j] = wx
                jac[row + 4, j] = wy
                jac[row + 5, j] = wz
            else:
                for i in range(6):
                    jac[row + i, j] = 0.0
        if columns[2, j]:
            jac[15, j], jac[16, j], jac[17, j] = wx, wy, wz
        else:
            jac[15, j] = jac[16, j] = jac[17, j] = 0.0
    weighted_error[:] = error
    if yielding >= 0:
        first = 3 + 6 * yielding
        for i in range(first, first + 6):
            for j in range(nv):
                jac[i, j] *= yield_weight
            weighted_error[i] *= yield_weight


@kernel
def clip_joints(
    joints: NDArray[np.float64], lower: NDArray[np.float64], upper: NDArray[np.float64]
) -> bool:
    """Clamp ``joints`` to ``[lower, upper]`` in place; whether any was outside."""
    outside = False
    for i in range(joints.size):
        x = joints[i]
        if x < lower[i]:
            joints[i] = lower[i]
            outside = True
        elif x > upper[i]:
            joints[i] = upper[i]
            outside = True
    return outside


@kernel
def leg_limits_hit(
    joints: NDArray[np.float64],
    leg: NDArray[np.intp],
    step: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    held: NDArray[np.bool_],
) -> bool:
    """One round of ``MeasuredKinematics.sole_correction``'s active set: whether ``step`` (on the
    ``leg`` entries of ``joints``) takes a joint not yet ``held`` past its limit in the step's
    direction; every joint it takes past one is added to ``held``."""
    hit = False
    for i in range(leg.size):
        after = joints[leg[i]] + step[i]
        out = (after < lower[i] and step[i] < 0.0) or (after > upper[i] and step[i] > 0.0)
        if out:
            hit = hit or not held[i]
            held[i] = True
    return hit

"""Compiled kernels of the IK's per-tick step and the sole correction (``walker.jit.kernel``).

Pinocchio computes the kinematics (placements, joint Jacobians, the COM and its Jacobian); these
kernels do the arithmetic on its arrays that would cost a numpy or Pinocchio call per 3-vector:
the stacked task error with its rotation logarithms, the stacked Jacobian built from the joint
Jacobians (the two in one call for the step, ``track_system``), the clamping to the joint limits,
the sole correction's configuration and a round of its active set, the measured configuration
with its base quaternion, and the full inertia matrix of the contact inverse dynamics from the
triangle Pinocchio fills.

``track_system`` is the step's error, its system and the step itself in one call, each when its
``mode`` has the bit (``ERROR_ONLY``, ``SYSTEM_ONLY``, ``SOLVE``; ``STEP`` is all three), after
``FootReach.check`` of upright soles with ``REACH`` (Python's floats in Python's order). The
error: COM, left sole position and rotation, right sole position and
rotation, torso rotation (3 rows each), then the posture rows
``(home - q[posture_q]) * posture_weight``. Positions are target less current (``*_now``,
Pinocchio's). Rotation ``k`` (left sole, right sole, torso) is ``log3(R_now^T)``
(``R^T``: Pinocchio's Fortran-ordered matrix read in C order) when bit ``k`` of ``identity`` is
set (an upright target: ``I R^T`` is ``R^T``, and its target is not read) and else
``log3(R_target R_now^T)``, the product formed in the table's ``products[k]``. Its norms are
``math.hypot``'s, the larger of two is Python's
``max``, and the squared error is the six blocks' norms squared in row order, plus the posture
rows' squares summed in row order when there are fewer than ``POSTURE_DOT_ROWS`` (the caller
adds ``np.dot``'s for more); without the error it is the table's ``GIVEN_SQUARED_AT``. With the
system's bit, and when the squared error is finite, the system (``_task_jacobian``)
damped with ``damping + error_damping * squared``, and with ``SOLVE`` the step solved from it
into the table's ``rhs`` (``normal_solve_into``).

It takes the step's own arrays as two tables (``track_tables``: floats and ints, made once;
the tracker holds views of them, ``track_views``) and Pinocchio's and the targets' as one table
of their addresses (``track_addresses``, and ``bind_targets`` for the targets, whose arrays the
per-tick callers write in place, so a target is bound once; ``floats_at`` makes each an array
without a copy): fewer arguments to type, lower and unbox, for numba's first compile and for
every call (an array argument costs 0.05-0.2 us to unbox). The kernels it calls
are called once each (a loop over the three rotations, one over the six norms), at most two
deep, and read matrices into floats once: numba's first compile grows with the code it types
and lowers, and each kernel inside another is linked and optimized again with it.
Each operation is the one Pinocchio or numpy performs, in the same order, so the results are
the same to the bit (the tests compare them with Pinocchio's and with the interpreted kernels):

- ``log3_into`` is ``pinocchio::log3`` (``spatial/log.hxx``): the rotation renormalized, the
  angle from the trace (``acos``, or its expansion near 0 and pi), ``theta / sin(theta)`` times
  the antisymmetric part, and the singular branch near pi.
- ``measured_configuration``'s quaternion is Eigen's ``Quaternion(Matrix3)`` (Shepperd's method).
- ``hypot3`` is ``math.hypot`` of three coordinates (CPython's ``vector_norm``), which the
  residual's norms were taken with.
- ``symmetric_from_upper`` is ``np.triu(m) + np.triu(m, 1).T`` on the upper triangle that
  ``crba`` fills: each entry the sum with the zero the other triangle contributes (so a ``-0.0``
  becomes ``0.0``, as in numpy's sum).
- a frame's Jacobian in world-aligned axes at the frame's origin is Pinocchio's
  ``getFrameJacobian(LOCAL_WORLD_ALIGNED)`` (``translateJointJacobian``): on the columns of the
  joints that support the frame, the joint Jacobian's linear rows less ``p x omega``; zero
  elsewhere.

The products BLAS and LAPACK compute on the step's matrices (``J^T J``, ``J^T e``, the Cholesky
solve) stay BLAS's and LAPACK's, as a loop would sum in another order: ``track_system``'s
solve calls SciPy's ``dsyrk``, ``dgemv`` and
``dposv`` (``lapack.normal_solve_into``), the routines the interpreted step calls through
``scipy.linalg``, on the damping's diagonal for ``dsyrk`` to add ``J^T J`` to.
Two small sums are written as OpenBLAS forms them, so that they need no call of their own: a
target rotation times a measured one's transpose (``dgemm``: each entry's three products summed
in order with fused multiply-adds, ``fma``) and the posture rows' squared norm of fewer than
``POSTURE_DOT_ROWS`` rows (``ddot``: added one by one); the tests compare both with numpy's.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.fma import fma
from walker.jit import inline, kernel
from walker.kinematics.lapack import FORTRAN_INTS, ROUTINES, normal_solve_into
from walker.memory import address_of, floats_at, int32s_at

# np.dot of a vector with itself sums its first rows one by one in OpenBLAS's ddot, below the
# block its vector kernel takes (16): ``track_system``'s posture sum is that sum for fewer rows
POSTURE_DOT_ROWS = 16


__all__ = [
    "ANKLE_OFFSET_AT",
    "CONSTANTS",
    "DAMPING_AT",
    "ERROR_AND_SYSTEM",
    "ERROR_DAMPING_AT",
    "ERROR_ONLY",
    "GIVEN_SQUARED_AT",
    "MAX_SEPARATION_AT",
    "POSTURE_DOT_ROWS",
    "POSTURE_WEIGHT_AT",
    "SOLVE",
    "STEP",
    "SYSTEM_ONLY",
    "SYSTEM_STEP",
    "YIELD_WEIGHT_AT",
    "NEXT_ROW",
    "OUT_OF_REACH",
    "REACH",
    "TARGETS",
    "bind_targets",
    "clip_joints",
    "correction_configuration",
    "hypot3",
    "leg_limits_hit",
    "log3_into",
    "measured_configuration",
    "sole_error",
    "symmetric_from_upper",
    "track_addresses",
    "track_system",
    "track_tables",
    "track_views",
]


@kernel
def log3_into(m: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out[:] = pinocchio.log3(m)`` (3), bit for bit.

    Eigen's sums of three terms are reproduced as the wheel evaluates them: a contiguous
    vector's squared norm as ``(x0^2 + x1^2) + x2^2`` (a packet of two, then the rest), the
    trace as ``r00 + (r11 + r22)`` (its unroller halves). The entries are read once into floats
    (fewer array accesses for numba to type and lower). Callers pass C-ordered matrices (a
    transposed view of Pinocchio's Fortran-ordered ones) and a slice of their output, so that
    it compiles once.
    """
    eps = 2.220446049250313e-16
    prec = 6.055454452393343e-06  # TaylorSeriesExpansion<double>::precision<2>(), eps^(1/3)
    m00, m01, m10, m11, m20, m21 = m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[2, 0], m[2, 1]
    # renormalize_rotation_matrix: columns 0 and 1 normalized, then c2 = c0 x c1, c0 = c1 x c2
    n0 = math.sqrt((m00 * m00 + m10 * m10) + m20 * m20)
    n1 = math.sqrt((m01 * m01 + m11 * m11) + m21 * m21)
    r00, r10, r20, r01, r11, r21 = m00 / n0, m10 / n0, m20 / n0, m01 / n1, m11 / n1, m21 / n1
    r02 = r10 * r21 - r20 * r11
    r12 = r20 * r01 - r00 * r21
    r22 = r00 * r11 - r10 * r01
    r00 = r11 * r22 - r21 * r12
    r10 = r21 * r02 - r01 * r22
    r20 = r01 * r12 - r11 * r02
    tr = r00 + (r11 + r22)
    cos_value = (tr - 1.0) / 2.0
    if cos_value >= -1.0 + prec:  # the nominal branch
        expansion = math.sqrt(2.0 * (1.0 - cos_value) + eps * eps)
        if tr <= 3.0 - prec:
            theta = math.acos(cos_value) if tr >= -1.0 + prec else math.pi - expansion
        else:
            theta = expansion
        a0, a1, a2 = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
        if theta >= prec:
            t = theta / math.sin(theta)
        else:
            sq = (a0 * a0 + a1 * a1) + a2 * a2
            t = 1.0 + sq / 6.0 + sq * sq * 3.0 / 40.0
        out[0], out[1], out[2] = t * a0, t * a1, t * a2
        return
    # near pi: pinocchio's compute_theta_axis<i0>, i0 the largest diagonal term's (i1, i2 the
    # next two, cyclically): val, r[i2, i1], r[i1, i2], r[i1, i0] + r[i0, i1], r[i2, i0] + r[i0, i2]
    v0, v1, v2 = 2.0 * r00 - tr + 1.0, 2.0 * r11 - tr + 1.0, 2.0 * r22 - tr + 1.0
    if v0 >= v1:
        i0 = 0 if v0 >= v2 else 2
    else:
        i0 = 1 if v1 >= v2 else 2
    if i0 == 0:
        val, upper, lower, near, far = v0, r21, r12, r10 + r01, r20 + r02
    elif i0 == 1:
        val, upper, lower, near, far = v1, r02, r20, r21 + r12, r01 + r10
    else:
        val, upper, lower, near, far = v2, r10, r01, r02 + r20, r12 + r21
    s = math.sqrt(val + eps + eps * eps) * (1.0 if upper >= lower else -1.0)
    # the axis's i0, i1 and i2 coordinates, then in the order 0, 1, 2
    a0, a1, a2 = s / 2.0, 1.0 / (2.0 * s) * near, 1.0 / (2.0 * s) * far
    w = 1.0 / (2.0 * s) * (upper - lower)
    if i0 == 0:
        x0, x1, x2 = a0, a1, a2
    elif i0 == 1:
        x0, x1, x2 = a2, a0, a1
    else:
        x0, x1, x2 = a1, a2, a0
    norm = math.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
    theta = 2.0 * math.atan2(norm, w)
    out[0], out[1], out[2] = theta * (x0 / norm), theta * (x1 / norm), theta * (x2 / norm)


# TaylorSeriesExpansion<double>::precision<3>(), eps^(1/4): exp6's and exp3's switch to series
_SERIES_PRECISION = 2.220446049250313e-16**0.25


@inline
def integrate_into(
    q: NDArray[np.float64], v: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out[:] = pinocchio.integrate(model, q, v)`` for a model of a free flyer (``q[:7]``,
    ``v[:6]``) and one-coordinate joints (``q + v`` each), bit for bit: the free flyer's
    ``SpecialEuclideanOperationTpl<3>::integrate_impl`` (``quaternion::exp6`` of ``v``, the
    position ``quat * exp6's translation + q``, the quaternion ``quat * exp3(w)`` with its sign
    turned to the side of ``quat`` and ``firstOrderNormalize``d) as the wheel evaluates it:
    a 3-vector's squared norm ``(x^2 + y^2) + z^2``, a 4-vector's dot product
    ``(a0 b0 + a2 b2) + (a1 b1 + a3 b3)`` (two packets of two), Eigen's ``_transformVector``
    and its SSE quaternion product for doubles."""
    eps2 = 2.220446049250313e-16 * 2.220446049250313e-16
    vx, vy, vz, wx, wy, wz = v[0], v[1], v[2], v[3], v[4], v[5]
    # exp6: the translation
    s2 = (wx * wx + wy * wy) + wz * wz
    t2 = s2 + eps2
    t = math.sqrt(t2)
    st, ct = math.sin(t), math.cos(t)
    inv_t2 = 1.0 / t2
    if t < _SERIES_PRECISION:
        a_wxv, a_w2 = 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        a_wxv, a_w2 = (1.0 - ct) * inv_t2, (t - st) * inv_t2 / t
    c0, c1, c2 = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx  # w x v
    d0, d1, d2 = wy * c2 - wz * c1, wz * c0 - wx * c2, wx * c1 - wy * c0  # w x (w x v)
    e0, e1, e2 = (
        (vx + a_wxv * c0) + a_w2 * d0,
        (vy + a_wxv * c1) + a_w2 * d1,
        (vz + a_wxv * c2) + a_w2 * d2,
    )
    # exp3(w): the rotation's quaternion (x, y, z, w)
    if s2 > _SERIES_PRECISION:
        angle = math.sqrt(s2 + eps2)
        half = math.sin(0.5 * angle)
        bx, by, bz = half * (wx / angle), half * (wy / angle), half * (wz / angle)
        bw = math.cos(0.5 * angle)
    else:
        h = s2 / 4.0
        f = 0.5 * (1.0 - h / 6.0 + h * h / 120.0)
        bx, by, bz, bw = f * wx, f * wy, f * wz, 1.0 - h / 2.0 + h * h / 24.0
    ax, ay, az, aw = q[3], q[4], q[5], q[6]
    # quat * e (_transformVector: uv = 2 (vec x e), e + w uv + vec x uv), plus q's position
    u0, u1, u2 = ay * e2 - az * e1, az * e0 - ax * e2, ax * e1 - ay * e0
    u0, u1, u2 = u0 + u0, u1 + u1, u2 + u2
    out[0] = ((e0 + aw * u0) + (ay * u2 - az * u1)) + q[0]
    out[1] = ((e1 + aw * u1) + (az * u0 - ax * u2)) + q[1]
    out[2] = ((e2 + aw * u2) + (ax * u1 - ay * u0)) + q[2]
    # quat * b, as Eigen's quat_product for SSE doubles pairs its terms
    rx = (aw * bx + ay * bz) - (az * by - ax * bw)
    ry = (aw * by + ay * bw) + (az * bx - ax * bz)
    rz = (aw * bz - ay * bx) + (az * bw + ax * by)
    rw = (aw * bw - ay * by) - (az * bz + ax * bx)
    if (rx * ax + rz * az) + (ry * ay + rw * aw) < 0.0:
        rx, ry, rz, rw = -rx, -ry, -rz, -rw
    alpha = (3.0 - ((rx * rx + rz * rz) + (ry * ry + rw * rw))) / 2.0
    out[3], out[4], out[5], out[6] = rx * alpha, ry * alpha, rz * alpha, rw * alpha
    for i in range(7, q.size):
        out[i] = q[i] + v[i - 1]


# TaylorSeriesExpansion<double>::precision<2>(), eps^(1/3): log3's switch to its series
_LOG_PRECISION = 2.220446049250313e-16 ** (1.0 / 3.0)


@inline
def difference_into(
    q0: NDArray[np.float64], q1: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out[:] = pinocchio.difference(model, q0, q1)`` for ``integrate_into``'s models, bit for
    bit: the free flyer's ``difference_impl`` (``log6`` of ``conj(quat0) * quat1`` and of the
    position difference turned by ``conj(quat0)``: ``quaternion::log3`` and the linear part's
    ``vec - w x vec / 2 + beta w x (w x vec)``), with ``integrate_into``'s quaternion product,
    ``_transformVector`` and squared norms, and the joints' differences."""
    eps2 = 2.220446049250313e-16 * 2.220446049250313e-16
    ax, ay, az, aw = -q0[3], -q0[4], -q0[5], q0[6]  # conj(quat0)
    bx, by, bz, bw = q1[3], q1[4], q1[5], q1[6]
    p0, p1, p2 = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    u0, u1, u2 = ay * p2 - az * p1, az * p0 - ax * p2, ax * p1 - ay * p0
    u0, u1, u2 = u0 + u0, u1 + u1, u2 + u2
    e0 = (p0 + aw * u0) + (ay * u2 - az * u1)
    e1 = (p1 + aw * u1) + (az * u0 - ax * u2)
    e2 = (p2 + aw * u2) + (ax * u1 - ay * u0)
    rx = (aw * bx + ay * bz) - (az * by - ax * bw)
    ry = (aw * by + ay * bw) + (az * bx - ax * bz)
    rz = (aw * bz - ay * bx) + (az * bw + ax * by)
    rw = (aw * bw - ay * by) - (az * bz + ax * bx)
    # quaternion::log3 of (rx, ry, rz, rw), its angle theta
    squared = (rx * rx + ry * ry) + rz * rz
    norm = math.sqrt(squared + eps2)
    sign = 1.0 if rw >= 0.0 else -1.0
    pw = sign * rw
    half = math.atan2(norm, pw)
    if squared < _LOG_PRECISION:
        theta = 2.0 * (1.0 - squared / (pw * pw) / 3.0) * (norm / pw)
        th2_2 = theta * theta / 4.0
        inv_sinc = 2.0 * (1.0 + th2_2 / 6.0 + 7.0 / 360.0 * th2_2 * th2_2)
    else:
        theta = 2.0 * half
        inv_sinc = theta / math.sin(half)
    w0, w1, w2 = inv_sinc * (sign * rx), inv_sinc * (sign * ry), inv_sinc * (sign * rz)
    t2 = (w0 * w0 + w1 * w1) + w2 * w2
    if theta <= _SERIES_PRECISION:
        beta = (1.0 / 3.0 - t2 / 4.0 / 45.0) / 4.0
    else:
        beta = 1.0 / t2 - pw / norm * 0.5 / theta
    c0, c1, c2 = w1 * e2 - w2 * e1, w2 * e0 - w0 * e2, w0 * e1 - w1 * e0
    d0, d1, d2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
    out[0] = (e0 - 0.5 * c0) + beta * d0
    out[1] = (e1 - 0.5 * c1) + beta * d1
    out[2] = (e2 - 0.5 * c2) + beta * d2
    out[3], out[4], out[5] = w0, w1, w2
    for i in range(7, q0.size):
        out[i - 1] = q1[i] - q0[i]


_DBL_MIN = 2.2250738585072014e-308  # the smallest normal double


@kernel
def hypot3(a: float, b: float, c: float) -> float:
    """``math.hypot(a, b, c)``, bit for bit: CPython's ``vector_norm`` (``mathmodule.c``), the
    coordinates scaled by a power of two, squared and summed exactly but for two lossy
    fractions, and the square root corrected once. Each product ``x * y`` is taken with its
    rounding error exactly as CPython's ``dl_mul`` takes it (Dekker's ``mul12``: the same pair
    as ``fma(x, y, -x * y)`` gives wherever nothing underflows), written out at both places
    (a kernel of its own would be compiled, linked and optimized once more)."""
    x0 = abs(a)
    x1 = abs(b)
    x2 = abs(c)
    largest = 0.0
    if x0 > largest:
        largest = x0
    if x1 > largest:
        largest = x1
    if x2 > largest:
        largest = x2
    if math.isinf(largest):
        return largest
    if math.isnan(x0) or math.isnan(x1) or math.isnan(x2):
        return math.nan
    if largest == 0.0:
        return largest
    exponent = math.frexp(largest)[1]
    factor = 1.0
    if exponent < -1023:  # subnormal: scale to normal numbers first, as CPython recurses
        x0, x1, x2 = x0 / _DBL_MIN, x1 / _DBL_MIN, x2 / _DBL_MIN
        exponent = math.frexp(largest / _DBL_MIN)[1]
        factor = _DBL_MIN
    scale = math.ldexp(1.0, -exponent)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    split = 134217729.0  # 2^27 + 1
    for x in (x0 * scale, x1 * scale, x2 * scale):
        high = x * x
        t = split * x
        hx = t - (t - x)
        tx = x - hx
        low = (((hx * hx - high) + hx * tx) + tx * hx) + tx * tx
        total = csum + high
        frac2 += (csum - total) + high
        csum = total
        frac1 += low
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    high = -h * h
    t = split * -h
    hx = t - (t - -h)
    tx = -h - hx
    t = split * h
    hy = t - (t - h)
    ty = h - hy
    low = (((hx * hy - high) + hx * ty) + tx * hy) + tx * ty
    total = csum + high
    frac2 += (csum - total) + high
    csum = total
    frac1 += low
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale if factor == 1.0 else factor * (h / scale)


# The IK step's int table (``track_tables``): a header, then the posture joints' indices into
# the configuration, then which columns of the joint Jacobians move the left sole, the right
# sole and the torso (three rows of nv, 0 or 1). The header holds the sizes and where each block
# of the float table starts.
ROWS, VELOCITIES, POSTURE, WEIGHTED, JACOBIAN, NORMAL, NORMS, HOME, CONSTANTS = range(9)
PRODUCTS, RHS, CONFIGURATION, VELOCITY = 9, 10, 11, 12
HEADER = 13
# the float table's constants, from ``ints[CONSTANTS]`` on: the posture rows' weight, the
# yielding sole's, the damping and the error damping, the reach check's (``REACH``: the ankle
# point in the sole frame (3) [m] and the largest separation of the ankles [m],
# ``FootReach``'s), the squared error a ``SYSTEM_ONLY`` call damps with, and the time [s] over
# which a solved step's velocity is taken (0: none)
POSTURE_WEIGHT_AT, YIELD_WEIGHT_AT, DAMPING_AT, ERROR_DAMPING_AT, ANKLE_OFFSET_AT = range(5)
MAX_SEPARATION_AT, GIVEN_SQUARED_AT, VELOCITY_DT_AT = 7, 8, 9
CONSTANT_COUNT = 10
GIVEN_CONSTANTS = 8  # those ``track_tables`` is given
# ``track_system``'s modes, bits: the error, the system, and the step solved from the system
# (``normal_solve_into``)
ERROR_ONLY, SYSTEM_ONLY, SOLVE = 1, 2, 4
NEXT_ROW = 8  # after the call, the COM's and the soles' targets' addresses a row on
# first, ``FootReach.check`` of upright soles: ``info`` is ``OUT_OF_REACH`` and the first float
# the ankles' separation [m] when they are further apart than the legs reach (nothing else done)
REACH = 16
OUT_OF_REACH = -1000
ERROR_AND_SYSTEM = ERROR_ONLY | SYSTEM_ONLY
STEP = ERROR_AND_SYSTEM | SOLVE  # the error, the system and the step, in one call
SYSTEM_STEP = SYSTEM_ONLY | SOLVE  # the system and the step on a given squared error
# ``track_system``'s addresses (``track_addresses``): SciPy's dsyrk, dgemv and dposv (in
# ``normal_solve_into``'s order, so that the table is its ``routines``), then Pinocchio's arrays
# the step reads (the COM, the soles' origins, the soles' and the torso's rotations, the COM's
# Jacobian, the joint Jacobians) and the Fortran scalars' scratch
COM_NOW, LEFT_NOW, RIGHT_NOW = 3, 4, 5
LEFT_ROTATION, RIGHT_ROTATION, TORSO_ROTATION = 6, 7, 8
COM_JACOBIAN, JOINT_JACOBIANS, FORTRAN_SCALARS = 9, 10, 11
JOINT_LOWER, JOINT_UPPER = 12, 13  # the IK's joint limits
# the targets (``bind_targets``): the COM's and the soles' positions (3 each), the soles' and
# the torso's rotations (3, 3, C order)
COM_TARGET, LEFT_TARGET, RIGHT_TARGET, LEFT_GOAL, RIGHT_GOAL, TORSO_GOAL = range(14, 20)
ADDRESSES = 20
TARGETS = 6  # the targets' addresses, from COM_TARGET on


def track_tables(
    rows: int,
    posture_q: NDArray[np.intp],
    posture_home: NDArray[np.float64],
    columns: NDArray[np.bool_],
    constants: tuple[float, ...],
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """The IK step's two tables (``track_system``'s first two arguments): floats (the error,
    the weighted error, the stacked Jacobian, the normal matrix, the six block norms, the
    posture rows' home angles, ``constants`` (the first ``GIVEN_CONSTANTS``: the posture
    weight, the yield weight, the damping, the error damping and the reach check's), the rotation products' scratch (3, 3, 3), the step
    solved from the normal equations, ``rhs``, the configuration it takes to and the velocity
    that moves there over the ``VELOCITY_DT_AT`` constant, when set) and ints (the header, the posture joints' indices into the
    configuration, the ``columns`` (3, nv) as 0 and 1). ``track_views`` names them."""
    nv, posture = columns.shape[1], posture_q.size
    sizes = (rows, rows, rows * nv, nv * nv, 6, posture, CONSTANT_COUNT, 27, nv, nv + 1, nv)
    starts = np.cumsum((0, *sizes))
    ints = np.zeros(HEADER + posture + 3 * nv, dtype=np.intp)
    ints[ROWS], ints[VELOCITIES], ints[POSTURE] = rows, nv, posture
    ints[WEIGHTED : VELOCITY + 1] = starts[1:-1]
    ints[HEADER : HEADER + posture] = posture_q
    ints[HEADER + posture :] = columns.ravel()
    table = np.zeros(int(starts[-1]))
    table[ints[HOME] : ints[HOME] + posture] = posture_home
    table[ints[CONSTANTS] : ints[CONSTANTS] + GIVEN_CONSTANTS] = constants
    return table, ints


def track_views(table: NDArray[np.float64], ints: NDArray[np.intp]) -> dict[str, NDArray]:
    """The arrays of ``track_tables``' tables by name, views of the blocks ``track_system``
    reads and writes: ``jacobian`` (rows, nv) C-ordered and ``normal`` (nv, nv)
    Fortran-ordered, for BLAS and LAPACK to work on in place."""
    rows, nv, posture = ints[:3].tolist()
    at = ints.tolist()

    def block(k: int, size: int) -> NDArray[np.float64]:
        return table[at[k] : at[k] + size]

    return {
        "error": table[:rows],
        "weighted_error": block(WEIGHTED, rows),
        "jacobian": block(JACOBIAN, rows * nv).reshape(rows, nv),
        "normal": block(NORMAL, nv * nv).reshape(nv, nv).T,
        "norms": block(NORMS, 6),
        "posture_home": block(HOME, posture),
        "constants": block(CONSTANTS, CONSTANT_COUNT),
        "products": block(PRODUCTS, 27).reshape(3, 3, 3),
        "rhs": block(RHS, nv),
        "configuration": block(CONFIGURATION, nv + 1),
        "velocity": block(VELOCITY, nv),
        "posture_q": ints[HEADER : HEADER + posture],
        "columns": ints[HEADER + posture :].reshape(3, nv),
    }


def track_addresses(
    com_now: NDArray[np.float64],
    left_now: NDArray[np.float64],
    right_now: NDArray[np.float64],
    left_rotation: NDArray[np.float64],
    right_rotation: NDArray[np.float64],
    torso_rotation: NDArray[np.float64],
    com_jacobian: NDArray[np.float64],
    joint_jacobians: NDArray[np.float64],
    fortran: NDArray[np.int32],
    joint_lower: NDArray[np.float64],
    joint_upper: NDArray[np.float64],
) -> NDArray[np.int64]:
    """``track_system``'s address table: SciPy's routines (``lapack.ROUTINES``), then the data
    addresses of the arrays in Pinocchio's layout, which the kernel reads where they are
    (one argument, not eight to unbox a call): the COM (3), the soles' origins (3 each), the
    soles' and the torso's rotations (3, 3, Fortran order: read in C order, each is its
    transpose), the COM's Jacobian (3, nv) and the joint Jacobians (6, nv), both Fortran
    order, ``normal_solve_into``'s Fortran scalars (``lapack.fortran_ints``) and the joint
    limits the step's configuration is clamped to (nv - 6 each), then the targets' slots,
    empty until ``bind_targets`` fills them. The caller keeps the arrays alive (Pinocchio's
    data, ``fortran``) for as long as it passes the table.

    Raises:
        ValueError: if an array is not laid out as the kernel reads it.
    """
    out = np.zeros(ADDRESSES, dtype=np.int64)
    out[:3] = ROUTINES
    arrays = (
        (com_now, (3,)), (left_now, (3,)), (right_now, (3,)), (left_rotation, (3, 3)),
        (right_rotation, (3, 3)), (torso_rotation, (3, 3)), (com_jacobian, (3, -1)),
        (joint_jacobians, (6, -1)), (fortran, (FORTRAN_INTS,)), (joint_lower, (-1,)),
        (joint_upper, (-1,)),
    )  # fmt: skip
    for at, (array, shape) in enumerate(arrays, start=COM_NOW):
        expected = array.dtype == (np.int32 if at == FORTRAN_SCALARS else np.float64)
        size_ok = shape[0] < 0 or array.shape[0] == shape[0]
        if not (expected and array.flags.f_contiguous and size_ok):
            raise ValueError(f"track_addresses: argument {at - COM_NOW} is not {shape} laid out")
        out[at] = address_of(array)
    return out


def bind_targets(
    addresses: NDArray[np.int64], first: int, targets: tuple[NDArray[np.float64], ...]
) -> list[NDArray[np.float64]]:
    """Write the data addresses of ``targets`` into ``track_system``'s address table, from
    target slot ``first`` (0: the COM, 1 and 2: the soles' positions, 3 to 5: the soles' and
    the torso's rotations) on. A position is 3 floats, or rows of them (n, 3) for a caller that
    runs along them (``NEXT_ROW``); a rotation (3, 3). Each is read where it is, as float64 in
    C order: one laid out otherwise is copied. Returns the arrays the table points at (each
    target or its copy), which the caller keeps alive for as long as it passes the table.

    Raises:
        ValueError: if a target's shape is not a position's or a rotation's.
    """
    kept = []
    for slot, target in enumerate(targets, start=first):
        array = np.asarray(target)
        if array.dtype != np.float64 or not array.flags.c_contiguous:
            array = np.ascontiguousarray(array, dtype=np.float64)
        position = slot < LEFT_GOAL - COM_TARGET
        if (array.shape[-1:] != (3,) or array.ndim > 2) if position else array.shape != (3, 3):
            raise ValueError(f"bind_targets: target {slot} has shape {array.shape}")
        addresses[COM_TARGET + slot] = address_of(array)
        kept.append(array)
    return kept


@kernel
def _task_jacobian(
    table: NDArray[np.float64],
    ints: NDArray[np.intp],
    com_jacobian_t: NDArray[np.float64],
    joint_jacobians_t: NDArray[np.float64],
    left_position: NDArray[np.float64],
    right_position: NDArray[np.float64],
    yielding: int,
    damping: float,
) -> None:
    """``track_system``'s system in ``track_tables``' tables: the Jacobian's task rows from
    Pinocchio's joint Jacobians (``data.J``, world frame) and the COM's, each read as its
    transpose (``*_t``, (nv, 6) and (nv, 3) in C order: Pinocchio's Fortran-ordered memory).
    Rows 0-2 are the COM's, 3-8 the left sole's and 9-14 the right sole's 6-D Jacobians in world-aligned axes at the
    sole origins (``getFrameJacobian(LOCAL_WORLD_ALIGNED)``: on the columns that support the
    sole the joint Jacobian's linear rows less ``p x omega``, zero elsewhere), 15-17 the
    torso's angular rows; the posture rows are the caller's. With ``yielding`` 0 or 1 that
    sole's six rows, and its rows of the error in ``weighted_error`` (a copy of the error
    otherwise), are multiplied by the yield weight. ``normal`` becomes ``damping`` times the
    identity, for BLAS's ``dsyrk`` to add ``J^T J`` to (``beta = 1``): each entry is then
    ``damping + (J^T J)_ij``, the same sum as adding the damping to the diagonal of a
    ``J^T J`` formed alone, to the bit.
    """
    rows = ints[ROWS]
    nv = ints[VELOCITIES]
    normal = table[ints[NORMAL] : ints[NORMAL] + nv * nv]
    for i in range(nv * nv):
        normal[i] = 0.0
    for i in range(nv):
        normal[i * (nv + 1)] = damping
    first = ints[JACOBIAN]  # the Jacobian's entry (i, j) is table[first + i * nv + j]
    columns = ints[HEADER + ints[POSTURE] :]
    for j in range(nv):
        at = first + j  # row 0
        for i in range(3):
            table[at + i * nv] = com_jacobian_t[j, i]
        wx = joint_jacobians_t[j, 3]
        wy = joint_jacobians_t[j, 4]
        wz = joint_jacobians_t[j, 5]
        for foot in range(2):
            at = first + (3 + 6 * foot) * nv + j
            if columns[foot * nv + j]:
                p = left_position if foot == 0 else right_position
                # v - p x omega (Pinocchio's translateJointJacobian)
                table[at] = joint_jacobians_t[j, 0] - (p[1] * wz - p[2] * wy)
                table[at + nv] = joint_jacobians_t[j, 1] - (p[2] * wx - p[0] * wz)
                table[at + 2 * nv] = joint_jacobians_t[j, 2] - (p[0] * wy - p[1] * wx)
                table[at + 3 * nv] = wx
                table[at + 4 * nv] = wy
                table[at + 5 * nv] = wz
            else:
                for i in range(6):
                    table[at + i * nv] = 0.0
        on = columns[2 * nv + j] != 0
        at = first + 15 * nv + j
        table[at] = wx if on else 0.0
        table[at + nv] = wy if on else 0.0
        table[at + 2 * nv] = wz if on else 0.0
    weighted = table[ints[WEIGHTED] : ints[WEIGHTED] + rows]
    for i in range(rows):
        weighted[i] = table[i]
    if yielding >= 0:
        weight = table[ints[CONSTANTS] + YIELD_WEIGHT_AT]
        for i in range(3 + 6 * yielding, 9 + 6 * yielding):
            for j in range(first + i * nv, first + (i + 1) * nv):
                table[j] *= weight
            weighted[i] *= weight


@inline
def _solve_step(
    table: NDArray[np.float64],
    ints: NDArray[np.intp],
    addresses: NDArray[np.int64],
    q: NDArray[np.float64],
) -> tuple[int, bool]:
    """``track_system``'s ``SOLVE`` on the system it built: the step into the table's ``rhs``
    (``normal_solve_into``), the configuration it takes ``q`` to into ``configuration``
    (``integrate_into``), clamped to the joint limits (``clip_joints``), and, unless clamped
    and with a ``VELOCITY_DT_AT`` constant above 0, the velocity ``difference_into(q, that) /
    dt`` into ``velocity``; returns ``dposv``'s ``info`` and whether a joint was clamped."""
    rows, nv, constants = ints[ROWS], ints[VELOCITIES], ints[CONSTANTS]
    jacobian = table[ints[JACOBIAN] : ints[JACOBIAN] + rows * nv].reshape(rows, nv)
    normal = table[ints[NORMAL] : ints[NORMAL] + nv * nv].reshape(nv, nv).T
    weighted = table[ints[WEIGHTED] : ints[WEIGHTED] + rows]
    rhs = table[ints[RHS] : ints[RHS] + nv]
    fortran = int32s_at(addresses[FORTRAN_SCALARS], (FORTRAN_INTS,))
    info = normal_solve_into(jacobian, weighted, normal, rhs, addresses, fortran)
    if info != 0:
        return info, False
    configuration = table[ints[CONFIGURATION] : ints[CONFIGURATION] + nv + 1]
    integrate_into(q, rhs, configuration)
    lower = floats_at(addresses[JOINT_LOWER], (nv - 6,))
    upper = floats_at(addresses[JOINT_UPPER], (nv - 6,))
    clipped = clip_joints(configuration[7:], lower, upper)
    dt = table[constants + VELOCITY_DT_AT]
    if dt > 0.0 and not clipped:
        velocity = table[ints[VELOCITY] : ints[VELOCITY] + nv]
        difference_into(q, configuration, velocity)
        for i in range(nv):
            velocity[i] /= dt
    return info, clipped


@inline
def _task_error(
    table: NDArray[np.float64],
    ints: NDArray[np.intp],
    addresses: NDArray[np.int64],
    q: NDArray[np.float64],
    identity: int,
) -> float:
    """``track_system``'s ``ERROR_ONLY``: the error and the six block norms into the table, as
    the module docstring's ``track_system`` describes them; returns the squared error."""
    rows, posture, constants = ints[ROWS], ints[POSTURE], ints[CONSTANTS]
    error, norms = table[:rows], table[ints[NORMS] : ints[NORMS] + 6]
    products = table[ints[PRODUCTS] : ints[PRODUCTS] + 27].reshape(3, 3, 3)
    com_now = floats_at(addresses[COM_NOW], (3,))
    left_now = floats_at(addresses[LEFT_NOW], (3,))
    right_now = floats_at(addresses[RIGHT_NOW], (3,))
    com = floats_at(addresses[COM_TARGET], (3,))
    left = floats_at(addresses[LEFT_TARGET], (3,))
    right = floats_at(addresses[RIGHT_TARGET], (3,))
    for i in range(3):
        error[i] = com[i] - com_now[i]
        error[3 + i] = left[i] - left_now[i]
        error[9 + i] = right[i] - right_now[i]
    for k in range(3):  # left sole, right sole, torso: rows 6, 12, 15
        # R^T, C-ordered: Pinocchio's Fortran-ordered rotation read in C order
        now_t = floats_at(addresses[LEFT_ROTATION + k], (9,)).reshape(3, 3)
        rotation = now_t
        if not identity & (1 << k):
            target = floats_at(addresses[LEFT_GOAL + k], (9,)).reshape(3, 3)  # C order
            rotation = products[k]  # target @ now_t as OpenBLAS's dgemm forms it
            for i in range(3):
                for j in range(3):
                    first = target[i, 0] * now_t[0, j]
                    rotation[i, j] = fma(
                        target[i, 2], now_t[2, j], fma(target[i, 1], now_t[1, j], first)
                    )
        at = 6 + 6 * k - 3 * (k >> 1)  # 6, 12, 15
        log3_into(rotation, error[at : at + 3])
    home, weight = ints[HOME], table[constants + POSTURE_WEIGHT_AT]
    posture_sum = 0.0
    for k in range(posture):
        row = (table[home + k] - q[ints[HEADER + k]]) * weight
        error[18 + k] = row
        posture_sum += row * row
    squared = 0.0  # the six blocks' norms squared, in row order (0 + x is x for x >= 0)
    for b in range(6):
        norms[b] = hypot3(error[3 * b], error[3 * b + 1], error[3 * b + 2])
        squared += norms[b] * norms[b]
    if 0 < posture < POSTURE_DOT_ROWS:
        squared += posture_sum
    return squared


@kernel
def track_system(
    table: NDArray[np.float64],
    ints: NDArray[np.intp],
    addresses: NDArray[np.int64],
    q: NDArray[np.float64],
    identity: int,
    yielding: int,
    mode: int,
) -> tuple[float, float, float, float, float, int, bool]:
    """The IK step's error, system and step in ``track_tables``' tables (``track_views``'
    names), as the module docstring's ``track_system`` describes them, on Pinocchio's arrays and
    the targets at ``addresses`` (``track_addresses``' and ``bind_targets``'; with ``NEXT_ROW``
    in ``mode``, the COM's and the soles' target addresses move on by a row of three floats
    after the call, for a caller that runs along (n, 3) rows of them); returns the COM error's
    norm, the larger of the soles' position and of their rotation error norms, the torso's,
    the squared error (the given one, and zero errors, without ``ERROR_ONLY`` in ``mode``), and
    ``_solve_step``'s ``info`` and whether it clamped a joint (0 and False unless the step was
    solved)."""
    nv, constants = ints[VELOCITIES], ints[CONSTANTS]
    squared = table[constants + GIVEN_SQUARED_AT]
    if mode & REACH:  # FootReach.check's floats, in its order
        left = floats_at(addresses[LEFT_TARGET], (3,))
        right = floats_at(addresses[RIGHT_TARGET], (3,))
        reach = constants + ANKLE_OFFSET_AT
        a0, a1, a2 = table[reach], table[reach + 1], table[reach + 2]
        d0 = (left[0] + a0) - (right[0] + a0)
        d1 = (left[1] + a1) - (right[1] + a1)
        d2 = (left[2] + a2) - (right[2] + a2)
        separation = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if separation > table[constants + MAX_SEPARATION_AT]:
            return separation, 0.0, 0.0, 0.0, 0.0, OUT_OF_REACH, False
    if mode & ERROR_ONLY:
        squared = _task_error(table, ints, addresses, q, identity)
    if mode & NEXT_ROW:  # the COM's and the soles' next rows of targets
        for k in range(COM_TARGET, LEFT_GOAL):
            addresses[k] += 24  # 3 float64
    info, clipped = 0, False
    if mode & SYSTEM_ONLY and math.isfinite(squared):
        damping = table[constants + DAMPING_AT] + table[constants + ERROR_DAMPING_AT] * squared
        left_now = floats_at(addresses[LEFT_NOW], (3,))
        right_now = floats_at(addresses[RIGHT_NOW], (3,))
        com_jacobian_t = floats_at(addresses[COM_JACOBIAN], (3 * nv,)).reshape(nv, 3)
        joint_jacobians_t = floats_at(addresses[JOINT_JACOBIANS], (6 * nv,)).reshape(nv, 6)
        _task_jacobian(
            table, ints, com_jacobian_t, joint_jacobians_t, left_now, right_now, yielding, damping
        )
        if mode & SOLVE:
            info, clipped = _solve_step(table, ints, addresses, q)
    if not mode & ERROR_ONLY:
        return 0.0, 0.0, 0.0, 0.0, squared, info, clipped
    # blocks: COM, left position and rotation, right's, torso; max(a, b): a unless b is larger
    norms = table[ints[NORMS] : ints[NORMS] + 6]
    lp, lr, rp, rr = norms[1], norms[2], norms[3], norms[4]
    return norms[0], rp if rp > lp else lp, rr if rr > lr else lr, norms[5], squared, info, clipped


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


@kernel
def sole_error(
    error: NDArray[np.float64],
    target: NDArray[np.float64],
    position: NDArray[np.float64],
    rotation: NDArray[np.float64],
    frame_jacobian: NDArray[np.float64],
    leg: NDArray[np.intp],
    leg_jacobian: NDArray[np.float64],
) -> None:
    """A sole's 6-D error into ``error``: ``target - position``, then ``log3(rotation)``
    (``R_target R^T``, or ``R^T`` for an upright target, C-ordered); and the columns ``6 + leg``
    of the sole's Jacobian into ``leg_jacobian``."""
    for i in range(3):
        error[i] = target[i] - position[i]
    log3_into(rotation, error[3:6])
    for i in range(6):
        for k in range(leg.size):
            leg_jacobian[i, k] = frame_jacobian[i, 6 + leg[k]]


@kernel
def correction_configuration(
    q: NDArray[np.float64],
    measured: NDArray[np.float64],
    joints: NDArray[np.float64],
    leg: NDArray[np.intp],
    leg_base: NDArray[np.float64],
    leg_offsets: NDArray[np.float64],
    mix: bool,
) -> None:
    """``q = [measured[:7], joints]`` (a configuration on the measured base pose), with, when
    ``mix``, the ``leg`` joints ``leg_base[leg] + leg_offsets`` instead (``leg_offsets`` in the
    order of ``leg``)."""
    for i in range(7):
        q[i] = measured[i]
    for i in range(joints.size):
        q[7 + i] = joints[i]
    if mix:
        for k in range(leg.size):
            q[7 + leg[k]] = leg_base[leg[k]] + leg_offsets[k]


@kernel
def measured_configuration(
    q: NDArray[np.float64],
    base_position: NDArray[np.float64],
    base_rotation: NDArray[np.float64],
    joints: NDArray[np.float64],
) -> None:
    """``q = [base_position, quaternion (x y z w) of base_rotation, joints]`` (Pinocchio order),
    the quaternion as Eigen's ``Quaternion(Matrix3)`` forms it (Shepperd's method: from the
    trace when it is positive, else from the largest diagonal entry), bit for bit."""
    for i in range(3):
        q[i] = base_position[i]
    m = base_rotation
    t = m[0, 0] + (m[1, 1] + m[2, 2])  # Eigen's trace, as its unroller halves it
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        q[6] = 0.5 * t
        t = 0.5 / t
        q[3] = (m[2, 1] - m[1, 2]) * t
        q[4] = (m[0, 2] - m[2, 0]) * t
        q[5] = (m[1, 0] - m[0, 1]) * t
    else:
        i = 0
        if m[1, 1] > m[0, 0]:
            i = 1
        if m[2, 2] > m[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = math.sqrt(m[i, i] - m[j, j] - m[k, k] + 1.0)
        q[3 + i] = 0.5 * t
        t = 0.5 / t
        q[6] = (m[k, j] - m[j, k]) * t
        q[3 + j] = (m[j, i] + m[i, j]) * t
        q[3 + k] = (m[k, i] + m[i, k]) * t
    for i in range(joints.size):
        q[7 + i] = joints[i]


@kernel
def symmetric_from_upper(out: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
    """Writes into ``out`` (n, n) the symmetric matrix whose upper triangle (diagonal included)
    is ``upper``'s: ``np.triu(upper) + np.triu(upper, 1).T``, bit for bit."""
    n = upper.shape[0]
    for i in range(n):
        for j in range(i, n):
            value = upper[i, j]
            out[i, j] = value + 0.0  # triu(m) + the 0 of triu(m, 1).T
            if j > i:
                out[j, i] = 0.0 + value  # the 0 of triu(m) + triu(m, 1).T

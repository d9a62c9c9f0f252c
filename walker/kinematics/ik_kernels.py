"""Compiled kernels of the IK's per-tick step and the sole correction (``walker.jit.kernel``).

Pinocchio computes the kinematics (placements, joint Jacobians, the COM and its Jacobian); these
kernels do the arithmetic on its arrays that would cost a numpy or Pinocchio call per 3-vector:
the stacked task error with its rotation logarithms, the stacked Jacobian built from the joint
Jacobians (the two in one call for the step, ``track_system``), the clamping to the joint limits,
the sole correction's configuration and a round of its active set, the measured configuration
with its base quaternion, and the full inertia matrix of the contact inverse dynamics from the
triangle Pinocchio fills.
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
solve) stay in numpy and scipy outside the kernels, as a loop would sum in another order;
``stack_jacobian`` only writes the damping's diagonal for BLAS's ``dsyrk`` to add ``J^T J`` to.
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
from walker.jit import kernel

# np.dot of a vector with itself sums its first rows one by one in OpenBLAS's ddot, below the
# block its vector kernel takes (16): ``track_error``'s posture sum is that sum for fewer rows
POSTURE_DOT_ROWS = 16


__all__ = [
    "POSTURE_DOT_ROWS",
    "clip_joints",
    "correction_configuration",
    "hypot3",
    "leg_limits_hit",
    "log3_into",
    "measured_configuration",
    "sole_error",
    "stack_jacobian",
    "symmetric_from_upper",
    "track_error",
    "track_system",
]


@kernel
def _theta_axis(i0: int, val: float, r: NDArray[np.float64], out: NDArray[np.float64]) -> float:
    """``pinocchio::internal::compute_theta_axis<i0>`` on the renormalized rotation ``r``: the
    axis into ``out`` (3), the angle returned."""
    eps = 2.220446049250313e-16
    i1 = (i0 + 1) % 3
    i2 = (i0 + 2) % 3
    s = math.sqrt(val + eps + eps * eps) * (1.0 if r[i2, i1] >= r[i1, i2] else -1.0)
    out[i0] = s / 2.0
    out[i1] = 1.0 / (2.0 * s) * (r[i1, i0] + r[i0, i1])
    out[i2] = 1.0 / (2.0 * s) * (r[i2, i0] + r[i0, i2])
    w = 1.0 / (2.0 * s) * (r[i2, i1] - r[i1, i2])
    norm = math.sqrt((out[0] * out[0] + out[1] * out[1]) + out[2] * out[2])
    angle = 2.0 * math.atan2(norm, w)
    out[0] /= norm
    out[1] /= norm
    out[2] /= norm
    return angle


@kernel
def log3_into(
    m: NDArray[np.float64], scratch: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out[:] = pinocchio.log3(m)`` (3), bit for bit.

    ``scratch`` is (4, 3) of workspace: the renormalized rotation in its first three rows, an
    axis of the singular branch in its last. Eigen's sums of three terms are reproduced as the
    wheel evaluates them: a contiguous vector's squared norm as ``(x0^2 + x1^2) + x2^2`` (a
    packet of two, then the rest), the trace as ``r00 + (r11 + r22)`` (its unroller halves).
    Callers pass C-ordered matrices (a transposed view of Pinocchio's Fortran-ordered ones) and a
    slice of their output, so that it compiles once.
    """
    eps = 2.220446049250313e-16
    prec = 6.055454452393343e-06  # TaylorSeriesExpansion<double>::precision<2>(), eps^(1/3)
    r = scratch[:3]
    for i in range(3):
        for j in range(3):
            r[i, j] = m[i, j]
    # renormalize_rotation_matrix: columns 0 and 1 normalized, then c2 = c0 x c1, c0 = c1 x c2
    n0 = math.sqrt((r[0, 0] * r[0, 0] + r[1, 0] * r[1, 0]) + r[2, 0] * r[2, 0])
    n1 = math.sqrt((r[0, 1] * r[0, 1] + r[1, 1] * r[1, 1]) + r[2, 1] * r[2, 1])
    for i in range(3):
        r[i, 0] = r[i, 0] / n0
        r[i, 1] = r[i, 1] / n1
    r[0, 2] = r[1, 0] * r[2, 1] - r[2, 0] * r[1, 1]
    r[1, 2] = r[2, 0] * r[0, 1] - r[0, 0] * r[2, 1]
    r[2, 2] = r[0, 0] * r[1, 1] - r[1, 0] * r[0, 1]
    r[0, 0] = r[1, 1] * r[2, 2] - r[2, 1] * r[1, 2]
    r[1, 0] = r[2, 1] * r[0, 2] - r[0, 1] * r[2, 2]
    r[2, 0] = r[0, 1] * r[1, 2] - r[1, 1] * r[0, 2]
    tr = r[0, 0] + (r[1, 1] + r[2, 2])
    cos_value = (tr - 1.0) / 2.0
    if cos_value >= -1.0 + prec:  # the nominal branch
        expansion = math.sqrt(2.0 * (1.0 - cos_value) + eps * eps)
        if tr <= 3.0 - prec:
            theta = math.acos(cos_value) if tr >= -1.0 + prec else math.pi - expansion
        else:
            theta = expansion
        a0 = 0.5 * (r[2, 1] - r[1, 2])
        a1 = 0.5 * (r[0, 2] - r[2, 0])
        a2 = 0.5 * (r[1, 0] - r[0, 1])
        if theta >= prec:
            t = theta / math.sin(theta)
        else:
            sq = (a0 * a0 + a1 * a1) + a2 * a2
            t = 1.0 + sq / 6.0 + sq * sq * 3.0 / 40.0
        out[0] = t * a0
        out[1] = t * a1
        out[2] = t * a2
        return
    # near pi: the axis from the largest diagonal term
    v0 = 2.0 * r[0, 0] - tr + 1.0
    v1 = 2.0 * r[1, 1] - tr + 1.0
    v2 = 2.0 * r[2, 2] - tr + 1.0
    if v0 >= v1:
        i0, val = (0, v0) if v0 >= v2 else (2, v2)
    else:
        i0, val = (1, v1) if v1 >= v2 else (2, v2)
    axis = scratch[3]
    theta = _theta_axis(i0, val, r, axis)
    out[0] = theta * axis[0]
    out[1] = theta * axis[1]
    out[2] = theta * axis[2]


_DBL_MIN = 2.2250738585072014e-308  # the smallest normal double


@kernel
def _two_product(x: float, y: float) -> tuple[float, float]:
    """``x * y`` and its rounding error, exactly (Dekker's ``mul12``; the same pair as
    ``fma(x, y, -x * y)`` gives wherever nothing underflows)."""
    z = x * y
    split = 134217729.0  # 2^27 + 1
    t = split * x
    hx = t - (t - x)
    tx = x - hx
    t = split * y
    hy = t - (t - y)
    ty = y - hy
    return z, (((hx * hy - z) + hx * ty) + tx * hy) + tx * ty


@kernel
def hypot3(a: float, b: float, c: float) -> float:
    """``math.hypot(a, b, c)``, bit for bit: CPython's ``vector_norm`` (``mathmodule.c``), the
    coordinates scaled by a power of two, squared and summed exactly but for two lossy
    fractions, and the square root corrected once."""
    x0, x1, x2 = abs(a), abs(b), abs(c)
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
    for x in (x0 * scale, x1 * scale, x2 * scale):
        high, low = _two_product(x, x)
        total = csum + high
        frac2 += (csum - total) + high
        csum = total
        frac1 += low
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    high, low = _two_product(-h, h)
    total = csum + high
    frac2 += (csum - total) + high
    csum = total
    frac1 += low
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale if factor == 1.0 else factor * (h / scale)


@kernel
def _rotation_product(
    target: NDArray[np.float64], now_t: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out = target @ now_t`` (3x3) as OpenBLAS's ``dgemm`` forms it for numpy's ``np.dot``:
    each entry ``fma(a2, b2, fma(a1, b1, a0 * b0))``, the products summed in order with one
    rounding each (``tests/kinematics/test_ik_kernels.py`` compares it with ``np.dot``)."""
    for i in range(3):
        for j in range(3):
            first = target[i, 0] * now_t[0, j]
            out[i, j] = fma(target[i, 2], now_t[2, j], fma(target[i, 1], now_t[1, j], first))


@kernel
def track_error(
    error: NDArray[np.float64],
    com_now: NDArray[np.float64],
    com: NDArray[np.float64],
    left_now: NDArray[np.float64],
    left: NDArray[np.float64],
    right_now: NDArray[np.float64],
    right: NDArray[np.float64],
    scratch: NDArray[np.float64],
    left_rotation_t: NDArray[np.float64],
    right_rotation_t: NDArray[np.float64],
    torso_rotation_t: NDArray[np.float64],
    left_target: NDArray[np.float64],
    right_target: NDArray[np.float64],
    torso_target: NDArray[np.float64],
    products: NDArray[np.float64],
    identity: int,
    q: NDArray[np.float64],
    posture_q: NDArray[np.intp],
    posture_home: NDArray[np.float64],
    posture_weight: float,
) -> tuple[float, float, float, float, float, float]:
    """The IK's stacked error into ``error``: COM, left sole position and rotation, right sole
    position and rotation, torso rotation (3 rows each), then the posture rows. Returns the
    COM error's norm, the larger of the soles' position and of their rotation error norms, the
    torso's (``IKResult``'s errors; ``math.hypot``'s norms and Python's ``max``, bit for bit),
    the sum of the six 3-row blocks' squared norms (each norm squared, in row order) and the
    posture rows' squared norm summed in row order (what ``np.dot`` of fewer than
    ``POSTURE_DOT_ROWS`` rows gives: OpenBLAS's ``ddot`` adds them one by one below its block).

    Positions are target less current. Rotation ``k`` (left sole, right sole, torso) is
    ``log3(R_now^T)`` (``*_rotation_t``, C-ordered) when bit ``k`` of ``identity`` is set (an
    upright target: ``I R^T`` is ``R^T``, and ``*_target`` is not read) and else
    ``log3(R_target R_now^T)``, the product formed into ``products[k]`` as numpy's ``np.dot``
    forms it (``_rotation_product``). The posture rows are
    ``(home - q[posture_q]) * posture_weight``. ``scratch`` is ``log3_into``'s.
    """
    for i in range(3):
        error[i] = com[i] - com_now[i]
        error[3 + i] = left[i] - left_now[i]
        error[9 + i] = right[i] - right_now[i]
    if not identity & 1:
        _rotation_product(left_target, left_rotation_t, products[0])
    if not identity & 2:
        _rotation_product(right_target, right_rotation_t, products[1])
    if not identity & 4:
        _rotation_product(torso_target, torso_rotation_t, products[2])
    log3_into(left_rotation_t if identity & 1 else products[0], scratch, error[6:9])
    log3_into(right_rotation_t if identity & 2 else products[1], scratch, error[12:15])
    log3_into(torso_rotation_t if identity & 4 else products[2], scratch, error[15:18])
    posture = 0.0
    for k in range(posture_q.size):
        row = (posture_home[k] - q[posture_q[k]]) * posture_weight
        error[18 + k] = row
        posture += row * row
    c = hypot3(error[0], error[1], error[2])
    lp = hypot3(error[3], error[4], error[5])
    lr = hypot3(error[6], error[7], error[8])
    rp = hypot3(error[9], error[10], error[11])
    rr = hypot3(error[12], error[13], error[14])
    t = hypot3(error[15], error[16], error[17])
    squared = c * c + lp * lp + lr * lr + rp * rp + rr * rr + t * t
    # max(a, b) is a unless b is larger
    return c, rp if rp > lp else lp, rr if rr > lr else lr, t, squared, posture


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
    normal: NDArray[np.float64],
    damping: float,
) -> None:
    """The task rows of the IK's stacked Jacobian from Pinocchio's joint Jacobians (``data.J``,
    world frame) and the COM Jacobian: rows 0-2 the COM's, 3-8 the left sole's and 9-14 the
    right sole's 6-D Jacobians in world-aligned axes at the sole origins (``left_position``,
    ``right_position``), 15-17 the torso's angular rows. ``columns`` (3, nv) says which columns
    support the left sole, the right sole and the torso (zero elsewhere).

    With ``yielding`` 0 or 1 that sole's six rows, and its rows of ``error`` in
    ``weighted_error`` (a copy of ``error`` otherwise), are multiplied by ``yield_weight``.

    ``normal`` (nv, nv) becomes ``damping`` times the identity, for BLAS's ``dsyrk`` to add
    ``J^T J`` to (``beta = 1``): each entry is then ``damping + (J^T J)_ij``, the same sum as
    adding the damping to the diagonal of a ``J^T J`` formed alone, to the bit.
    """
    nv = jac.shape[1]
    for j in range(nv):
        for i in range(nv):
            normal[i, j] = damping if i == j else 0.0
    for j in range(nv):
        jac[0, j] = com_jacobian[0, j]
        jac[1, j] = com_jacobian[1, j]
        jac[2, j] = com_jacobian[2, j]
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
        on = columns[2, j]
        jac[15, j] = wx if on else 0.0
        jac[16, j] = wy if on else 0.0
        jac[17, j] = wz if on else 0.0
    for i in range(error.size):
        weighted_error[i] = error[i]
    if yielding >= 0:
        first = 3 + 6 * yielding
        for i in range(first, first + 6):
            for j in range(nv):
                jac[i, j] *= yield_weight
            weighted_error[i] *= yield_weight


@kernel
def track_system(
    error: NDArray[np.float64],
    com_now: NDArray[np.float64],
    com: NDArray[np.float64],
    left_now: NDArray[np.float64],
    left: NDArray[np.float64],
    right_now: NDArray[np.float64],
    right: NDArray[np.float64],
    scratch: NDArray[np.float64],
    left_rotation_t: NDArray[np.float64],
    right_rotation_t: NDArray[np.float64],
    torso_rotation_t: NDArray[np.float64],
    left_target: NDArray[np.float64],
    right_target: NDArray[np.float64],
    torso_target: NDArray[np.float64],
    products: NDArray[np.float64],
    identity: int,
    q: NDArray[np.float64],
    posture_q: NDArray[np.intp],
    posture_home: NDArray[np.float64],
    posture_weight: float,
    jac: NDArray[np.float64],
    com_jacobian: NDArray[np.float64],
    joint_jacobians: NDArray[np.float64],
    columns: NDArray[np.bool_],
    yielding: int,
    yield_weight: float,
    weighted_error: NDArray[np.float64],
    normal: NDArray[np.float64],
    damping: float,
    error_damping: float,
) -> float:
    """The IK step's system in one call: ``track_error`` (its arguments first), and, when the
    error's squared norm (the six blocks', plus the posture rows', fewer than
    ``POSTURE_DOT_ROWS``) is finite, ``stack_jacobian`` (its arguments next; the soles'
    positions are ``left_now`` and ``right_now``) with the damping
    ``damping + error_damping * squared``. Returns the squared norm."""
    norms = track_error(
        error, com_now, com, left_now, left, right_now, right, scratch, left_rotation_t,
        right_rotation_t, torso_rotation_t, left_target, right_target, torso_target, products,
        identity, q, posture_q, posture_home, posture_weight,
    )  # fmt: skip
    squared = norms[4]
    if posture_q.size > 0:
        squared += norms[5]
    if math.isfinite(squared):
        stack_jacobian(
            jac, com_jacobian, joint_jacobians, left_now, right_now, columns, yielding,
            yield_weight, error, weighted_error, normal, damping + error_damping * squared,
        )  # fmt: skip
    return squared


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
    scratch: NDArray[np.float64],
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
    log3_into(rotation, scratch, error[3:6])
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

"""The walking controller's per-tick arithmetic in one kernel: the estimator's steady step, the
tracking error, the LQR's ZMP demand, the momentum feed-forward, the support polygon's test, the
integrator and the COM command, written into one output block.

Each product is written as OpenBLAS forms it in the NumPy it stands for (``walker.fma``):
a 2x2 matrix product (``gemm``) forms entry (i, j) as ``fma(a_i1, b_1j, a_i0 b_0j)``, so the
command's ``Ad start`` is that, and the steady filters' ``F x``, ``H x`` and ``K y``, which
``_SteadyPair`` multiplies with the states in reverse order, are ``fma(f_s0, com, f_s1 dcm)``
per state ``s``; the LQR's ``[e, integral] K^T`` (a matrix-vector product, 3 terms) is
``fma(z2, k2, fma(z0, k0, z1 k1))``. Sums, differences, scalings and square roots are single
roundings either way, in the order the Python writes them. So the floats are those of the units'
NumPy and Python (``DcmEstimator``, ``DcmTracker``, ``SupportPolygon``) bit for bit.

Where a float decision could round another way than the Python it stands for, the kernel does
not guess: it returns a code (``NEED_*``) before it has changed any state, and the caller
answers the question as the Python does and calls again (``walker.control.tick``): the support
polygon to use (when the soles under it have moved), a point within ``_DECISIVE`` of an edge,
and a DCM error within the feed-forward's fade (``math.hypot`` is not a plain square root). A
demand outside the polygon is clipped by ``SupportPolygon.closest_boundary_point`` itself
(NEED_CLOSEST): it is asked on few ticks (pushes), and compiled it was a fifth of the kernel's
compile time.
"""

from __future__ import annotations

import math

from walker.control.support import _DECISIVE  # how far from an edge a float test decides [m]
from walker.fma import fma
from walker.jit import inline, kernel
from walker.planning import LEFT

__all__ = ["control_tick", "preview_shifts"]  # and the flags, codes and offsets below


# -- the flags (bits of ``flags``) -----------------------------------------------------------------
ESTIMATE = 1  # run both planes' steady-state Kalman step into the block
GIVEN = 2  # the estimate is ``est`` (plane, [COM, DCM]): copy it into the block
TRACK = 4  # then the error, demand, clip, integrator and command
MEASURED_INPUT = 8  # the filters' input is the measured ZMP less the offset (else the last CMP)
EXPECTED = 16  # ``expected`` holds the ZMP offset the commanded motion will make
HAS_COMMAND = 32  # the tracker has a command (else it starts from the estimate)
PREVIEW = 64  # row ``k`` of ``shift`` and ``planned`` is the momentum preview's

# -- what it returns ------------------------------------------------------------------------------
# 0 or 1: done, the demand inside or outside the support polygon; else, nothing changed but the
# block, and the caller is to answer and call again without ESTIMATE or GIVEN:
ESTIMATED = 2  # done, without TRACK: the estimate is in the block
NEED_POLYGON = -1  # the soles under the polygon are not those of ``key``
NEED_CONTAINS = -2  # the demand is within _DECISIVE of an edge: pass ``inside``
NEED_FADE = -3  # the DCM error is within the feed-forward's fade: pass ``fade``
# the demand is outside: write the polygon's closest point into the block's DESIRED and pass
# ``inside`` = CLIPPED_GIVEN (a rare tick: SupportPolygon.closest_boundary_point, not compiled)
NEED_CLOSEST = -4
CLIPPED_GIVEN = 2

_TOL = 1e-12  # SupportPolygon.contains's default tolerance [m]
# a square root this far inside [start, end] of the fade is on the same side as math.hypot
_FADE_MARGIN = 1e-12


# -- the output block (floats): each pair is (x, y) [m] unless noted ----------------------------
ZMP_REFERENCE, DEMAND, DESIRED, COM_REFERENCE, DCM_REFERENCE = 0, 2, 4, 6, 8
COM_ESTIMATE, DCM_ESTIMATE, COM_DESIRED, COM_VELOCITY = 10, 12, 14, 16  # velocity [m/s]
LEFT_FOOT, RIGHT_FOOT = 18, 21  # (x, y, z) each
DCM_PREVIEW, CLIPPED, ERROR = 24, 26, 28  # ERROR: (plane, [COM, DCM]), 4 floats
OUT_SIZE = 32

# -- the constants (``cfg``): the controller's and the model's -------------------------------------
C_FEEDBACK, C_INTEGRATOR, C_DT, C_SYNC, C_OMEGA = 0, 1, 2, 3, 4  # flags as 1.0 / 0.0; dt [s]
C_FEEDFORWARD, C_FADE_START, C_FADE_END = 5, 6, 7  # momentum_feedforward, momentum_fade [m]
C_K, C_AD, C_BD = 8, 11, 15  # the LQR gain (3), Ad by rows (4), Bd (2)
CFG_SIZE = 17


@inline
def _steady_step(m, x, u0, u1, com, dcm, out) -> None:
    """Both planes' steady Kalman step (``DcmEstimator``'s ``_SteadyPair``) into the block.

    ``m`` (4, 2, 2): F, H, K, B (column 0); ``x`` (2, 2): the state as the pair keeps it (rows
    DCM, COM; a column a plane), updated in place; ``u0``, ``u1``: the input per plane [m].
    """
    for j in range(2):
        u = u0 if j == 0 else u1
        c, d = x[1, j], x[0, j]
        p0 = fma(m[0, 0, 0], c, m[0, 0, 1] * d) + m[3, 0, 0] * u  # x = F x + B u
        p1 = fma(m[0, 1, 0], c, m[0, 1, 1] * d) + m[3, 1, 0] * u
        y0 = com[j] - fma(m[1, 0, 0], p0, m[1, 0, 1] * p1)  # y = z - H x
        y1 = dcm[j] - fma(m[1, 1, 0], p0, m[1, 1, 1] * p1)
        n0 = p0 + fma(m[2, 0, 0], y0, m[2, 0, 1] * y1)  # x = x + K y
        n1 = p1 + fma(m[2, 1, 0], y0, m[2, 1, 1] * y1)
        x[1, j], x[0, j] = n0, n1
        out[COM_ESTIMATE + j] = n0
        out[DCM_ESTIMATE + j] = n1


@inline
def _same_bits(a: float, b: float) -> bool:
    """Whether two finite floats have the same bits (0.0 and -0.0 differ; NaN never matches)."""
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


@inline
def _same_support(key, side: int, left, right, left_yaw, right_yaw, row: int) -> bool:
    """Whether the soles on the ground at ``row`` are those ``key`` holds (side, left x y z
    yaw, right x y z yaw): the ones the polygon was made of (``support_polygon``'s key)."""
    if key[0] != side:
        return False
    if side != LEFT:
        for i in range(3):
            if not _same_bits(left[row, i], key[1 + i]):
                return False
        if left_yaw[row] != key[4]:
            return False
    if side != -LEFT:
        for i in range(3):
            if not _same_bits(right[row, i], key[5 + i]):
                return False
        if right_yaw[row] != key[8]:
            return False
    return True


@inline
def _contains(edges, x: float, y: float) -> int:
    """``SupportPolygon.contains``'s fast path: 1 inside, 0 outside, -1 too close to tell."""
    for e in range(edges.shape[0]):
        gap = edges[e, 0] * x + edges[e, 1] * y - (edges[e, 2] + _TOL)
        if gap < -_DECISIVE:
            continue
        if gap > _DECISIVE:
            return 0
        return -1
    return 1


@inline
def _demand(flags: int, fade: float, cfg, row: int, k: int, state, zmp_reference, shift,
            expected, planned, integral, out) -> int:  # fmt: skip
    """The error, the LQR's demand and the momentum feed-forward into the block (``DcmTracker.
    feedback`` and ``feedforward``); 0, or NEED_FADE."""
    preview = (flags & PREVIEW) != 0
    for i in range(2):
        e0 = out[COM_ESTIMATE + i] - state[row, i, 0]
        e1 = out[DCM_ESTIMATE + i] - state[row, i, 1]
        if preview:
            e0 = e0 - shift[k, i, 0]
            e1 = e1 - shift[k, i, 1]
        out[ERROR + 2 * i] = e0
        out[ERROR + 2 * i + 1] = e1
        correction = 0.0
        if cfg[C_FEEDBACK] != 0.0:
            kk = C_K
            correction = -fma(integral[i], cfg[kk + 2], fma(e0, cfg[kk], e1 * cfg[kk + 1]))
        out[DEMAND + i] = zmp_reference[row, i] + correction
    gain = cfg[C_FEEDFORWARD]
    if (flags & EXPECTED) == 0 or not gain > 0.0:
        return 0
    if not math.isnan(fade):
        f = fade
    else:
        d0, d1 = out[ERROR + 1], out[ERROR + 3]
        error = math.sqrt(d0 * d0 + d1 * d1)
        if error <= cfg[C_FADE_START] * (1.0 - _FADE_MARGIN):
            f = 1.0  # math.hypot <= start too: fade_out is 1 exactly
        elif error >= cfg[C_FADE_END] * (1.0 + _FADE_MARGIN):
            f = 0.0
        else:
            return NEED_FADE
    if f > 0.0:
        scale = gain * f
        for i in range(2):
            extra = expected[i] - planned[k, i] if preview else expected[i]
            out[DEMAND + i] = out[DEMAND + i] + scale * extra
    return 0


@inline
def _command(flags: int, outside: bool, cfg, row: int, state, offset, integral, cmp, command,
             out) -> None:  # fmt: skip
    """Integrate the DCM error (not while clipped) and command the next [COM; DCM] (``DcmTracker
    .integrate`` and ``command``): the CMP into ``cmp``, the command into ``command`` (state,
    plane) and the block."""
    feedback = cfg[C_FEEDBACK] != 0.0
    if feedback and cfg[C_INTEGRATOR] != 0.0 and not outside:
        dt = cfg[C_DT]
        integral[0] = integral[0] + dt * out[ERROR + 1]
        integral[1] = integral[1] + dt * out[ERROR + 3]
    for j in range(2):
        cmp[j] = out[DESIRED + j] - offset[j]
    if not feedback:  # the plan's next row, replayed (the caller has sampled it)
        nxt = min(row + 1, state.shape[0] - 1)
        for j in range(2):
            command[0, j] = state[nxt, j, 0]
            command[1, j] = state[nxt, j, 1]
    else:
        sync, ad, bd = cfg[C_SYNC], C_AD, C_BD
        for j in range(2):
            c, d = out[COM_ESTIMATE + j], out[DCM_ESTIMATE + j]
            sc, sd = (command[0, j], command[1, j]) if (flags & HAS_COMMAND) != 0 else (c, d)
            s0 = sc + sync * (c - sc)
            s1 = sd + sync * (d - sd)
            command[0, j] = fma(cfg[ad + 1], s1, cfg[ad] * s0) + cfg[bd] * cmp[j]
            command[1, j] = fma(cfg[ad + 3], s1, cfg[ad + 2] * s0) + cfg[bd + 1] * cmp[j]
    omega = cfg[C_OMEGA]
    for j in range(2):
        out[COM_DESIRED + j] = command[0, j]
        out[COM_VELOCITY + j] = omega * (command[1, j] - command[0, j])


@kernel
def control_tick(flags: int, row: int, k: int, inside: int, fade: float, cfg, steady, x, est,
                 com, dcm, zmp, offset, expected, state, zmp_reference, left, right, left_yaw,
                 right_yaw, swing_side, shift, planned, key, edges, integral, cmp,
                 command, out) -> int:  # fmt: skip
    """One control tick's arithmetic (see the module docstring) into the block ``out``.

    Args:
        flags: the bits above (ESTIMATE, GIVEN, TRACK, ...).
        row, k: the plan's row of the tick; the momentum preview's nominal tick (PREVIEW).
        inside: -1, or whether the demand is inside the support polygon (1 or 0: NEED_CONTAINS's
            answer), or CLIPPED_GIVEN: outside, and the block's DESIRED is its closest point.
        fade: NaN, or the feed-forward's fade (NEED_FADE's answer).
        cfg: the constants (``C_*``).
        steady, x: the steady filters' F, H, K, B (4, 2, 2) and their state (ESTIMATE).
        est: the estimate (plane, [COM, DCM]) [m] (GIVEN).
        com, dcm, zmp, offset: the measured COM, DCM, ZMP and ZMP offset [m], (2,) each.
        expected: the offset the commanded motion will make [m], (2,) (EXPECTED).
        state, zmp_reference, left, right, left_yaw, right_yaw, swing_side: the plan's arrays.
        shift, planned: the momentum preview's shifts (n, 2, 2) and offsets (n, 2) [m].
        key, edges: the soles the support polygon is made of (``_same_support``) and its
            half-planes (m, 3) (``SupportPolygon``).
        integral, cmp, command: the tracker's state, updated in place: the DCM error's integral
            [m s] (2,), the CMP asked for [m] (2,), the command (state, plane) [m] (2, 2).
        out: the block, written (the offsets above).

    Returns:
        0 or 1 (done: the demand inside or outside the polygon), ESTIMATED, or a NEED_* code.
    """
    if (flags & ESTIMATE) != 0:
        measured = (flags & MEASURED_INPUT) != 0
        u0 = zmp[0] - offset[0] if measured else cmp[0]
        u1 = zmp[1] - offset[1] if measured else cmp[1]
        _steady_step(steady, x, u0, u1, com, dcm, out)
    elif (flags & GIVEN) != 0:
        for i in range(2):
            out[COM_ESTIMATE + i] = est[i, 0]
            out[DCM_ESTIMATE + i] = est[i, 1]
    if (flags & TRACK) == 0:
        return ESTIMATED
    if not _same_support(key, swing_side[row], left, right, left_yaw, right_yaw, row):
        return NEED_POLYGON
    if _demand(flags, fade, cfg, row, k, state, zmp_reference, shift, expected, planned,
               integral, out) == NEED_FADE:  # fmt: skip
        return NEED_FADE
    x_demand, y_demand = out[DEMAND], out[DEMAND + 1]
    if inside < 0:
        inside = _contains(edges, x_demand, y_demand)
        if inside < 0:
            return NEED_CONTAINS
    if inside == 0:
        return NEED_CLOSEST
    outside = inside == CLIPPED_GIVEN
    if not outside:
        out[DESIRED], out[DESIRED + 1] = x_demand, y_demand
    for i in range(2):
        out[CLIPPED + i] = out[DEMAND + i] - out[DESIRED + i] if outside else 0.0
    _command(flags, outside, cfg, row, state, offset, integral, cmp, command, out)
    preview = (flags & PREVIEW) != 0
    for i in range(2):
        out[ZMP_REFERENCE + i] = zmp_reference[row, i]
        out[COM_REFERENCE + i] = state[row, i, 0] + shift[k, i, 0] if preview else state[row, i, 0]
        out[DCM_REFERENCE + i] = state[row, i, 1] + shift[k, i, 1] if preview else state[row, i, 1]
        out[DCM_PREVIEW + i] = shift[k, i, 1] if preview else 0.0
    for i in range(3):
        out[LEFT_FOOT + i] = left[row, i]
        out[RIGHT_FOOT + i] = right[row, i]
    return 1 if outside else 0


@kernel
def preview_shifts(offsets, a: float, b: float, shift) -> None:
    """``MomentumPreview``'s shifts of the offsets ``offsets`` (n, 2) [m] into ``shift`` (zeros,
    (n, 2, 2): nominal tick, plane, [COM, DCM]), each plane's DCM backward from the end, then
    its COM forward from the start, at decay ``a`` and gain ``b = 1 - a`` per tick: the products
    and differences of ``tracker._preview_shifts``, in its order."""
    n = offsets.shape[0]
    for plane in range(2):
        for k in range(n - 2, -1, -1):
            shift[k, plane, 1] = a * shift[k + 1, plane, 1] - b * offsets[k, plane]
        for k in range(n - 1):
            shift[k + 1, plane, 0] = a * shift[k, plane, 0] + b * shift[k, plane, 1]

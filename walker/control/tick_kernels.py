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
from walker.planning.reference import BLOCK_OFFSETS
from walker.walking_state import DOUBLE_SUPPORT, LEFT_STANCE, RIGHT_STANCE, STANDING

__all__ = ["control_tick", "preview_shifts", "decode"]  # and the flags, codes and offsets below


# -- the flags (bits of ``flags``) -----------------------------------------------------------------
ESTIMATE = 1  # both planes' steady-state Kalman step into the block (else the block holds it)
FAST = 2  # first test that the caller knows the tick's phase and rows (else NEED_SLOW)
TRACK = 4  # then the error, demand, clip, integrator and command
MEASURED_INPUT = 8  # the filters' input is the measured ZMP less the offset (else the last CMP)
EXPECTED = 16  # ``expected`` holds the ZMP offset the commanded motion will make
HAS_COMMAND = 32  # the tracker has a command (else it starts from the estimate)
PREVIEW = 64  # the momentum preview's shifts apply (its nominal tick from ``ints``)

# -- what it returns ------------------------------------------------------------------------------
# 0 to 23: done, ``outside + 2 * walking_state + 8 * (swing_side + 1)`` (``decode``); else, nothing
# changed but the block, and the caller is to answer and call again without ESTIMATE:
ESTIMATED = 24  # done, without TRACK: the estimate is in the block
NEED_POLYGON = -1  # the soles under the polygon are not those ``cfg`` keeps (C_KEY)
NEED_CONTAINS = -2  # the demand is within _DECISIVE of an edge: pass ``inside``
NEED_FADE = -3  # the DCM error is within the feed-forward's fade: pass ``fade``
# the demand is outside: write the polygon's closest point into the block's DESIRED and pass
# ``inside`` = CLIPPED_GIVEN (a rare tick: SupportPolygon.closest_boundary_point, not compiled)
NEED_CLOSEST = -4
NEED_SLOW = -5  # (FAST) the tick is not one the caller's ``ints`` know: nothing done at all
CLIPPED_GIVEN = 2

_TOL = 1e-12  # SupportPolygon.contains's default tolerance [m]
# a square root this far inside [start, end] of the fade is on the same side as math.hypot
_FADE_MARGIN = 1e-12


# -- the output block (floats): each pair is (x, y) [m] unless noted ----------------------------
ZMP_REFERENCE, DEMAND, DESIRED, COM_REFERENCE, DCM_REFERENCE = 0, 2, 4, 6, 8
COM_ESTIMATE, DCM_ESTIMATE, COM_DESIRED, COM_VELOCITY = 10, 12, 14, 16  # velocity [m/s]
LEFT_FOOT, RIGHT_FOOT = 18, 21  # (x, y, z) each
DCM_PREVIEW, CLIPPED, ERROR = 24, 26, 28  # ERROR: (plane, [COM, DCM]), 4 floats
YAWS = 32  # the plan's left and right sole and base headings [rad]
OUT_SIZE = 35

# -- the constants (``cfg``): the controller's and the model's -------------------------------------
C_FEEDBACK, C_INTEGRATOR, C_DT, C_SYNC, C_OMEGA = 0, 1, 2, 3, 4  # flags as 1.0 / 0.0; dt [s]
C_FEEDFORWARD, C_FADE_START, C_FADE_END = 5, 6, 7  # momentum_feedforward, momentum_fade [m]
C_K, C_AD, C_BD = 8, 11, 15  # the LQR gain (3), Ad by rows (4), Bd (2)
# the soles the support polygon was made of (written by the caller): side, left x y z yaw,
# right x y z yaw (NaN: none yet)
C_KEY = 17
CFG_SIZE = 26

# -- the ticks (``ints``): what the caller knows of the tick's phase and plan ---------------------
I_FIRST, I_END = 0, 1  # a tick ``first < tick < end`` is in the phase the caller knows (FAST)
I_SHIFT, I_CAP = 2, 3  # the preview's nominal tick: min(tick + shift, cap)
I_PLAN_FIRST, I_ROWS = 4, 5  # the plan's first tick and its rows
I_SAMPLED_FIRST, I_SAMPLED_END = 6, 7  # the plan's rows [first, end) known sampled (FAST)
I_DOUBLE_FROM = 8  # from this tick on, the phase's ticks without a swing are double support
INTS_SIZE = 9

# -- the tracker's state (``tracker``): the integral (2) [m s], CMP (2) [m], command (state, plane)
T_INTEGRAL, T_CMP, T_COMMAND = 0, 2, 4
TRACKER_SIZE = 8

# -- the plan's block (``walker.planning.Plan.block``): each array's offset in floats per row
P_ZMP, P_STATE = BLOCK_OFFSETS["zmp"], BLOCK_OFFSETS["state"]
P_LEFT, P_RIGHT = BLOCK_OFFSETS["left_foot"], BLOCK_OFFSETS["right_foot"]
P_LEFT_YAW, P_RIGHT_YAW = BLOCK_OFFSETS["left_yaw"], BLOCK_OFFSETS["right_yaw"]
P_BASE_YAW = BLOCK_OFFSETS["base_yaw"]


def decode(code: int) -> tuple[bool, int, int]:
    """A done tick's code as (demand outside the support polygon, walking state, swing side)."""
    return bool(code & 1), (code >> 1) & 3, (code >> 3) - 1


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
def _same_support(cfg, side: int, plan, n: int, row: int) -> bool:
    """Whether the soles on the ground at ``row`` of the plan's block ``plan`` (``n`` rows) are
    those ``cfg`` keeps from C_KEY (side, left x y z yaw, right x y z yaw): the ones the polygon
    was made of (``support_polygon``'s key)."""
    if cfg[C_KEY] != side:
        return False
    if side != LEFT:
        for i in range(3):
            if not _same_bits(plan[n * P_LEFT + 3 * row + i], cfg[C_KEY + 1 + i]):
                return False
        if plan[n * P_LEFT_YAW + row] != cfg[C_KEY + 4]:
            return False
    if side != -LEFT:
        for i in range(3):
            if not _same_bits(plan[n * P_RIGHT + 3 * row + i], cfg[C_KEY + 5 + i]):
                return False
        if plan[n * P_RIGHT_YAW + row] != cfg[C_KEY + 8]:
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
def _demand(flags: int, fade: float, cfg, state: int, zmp: int, k: int, plan, shift, expected,
            planned, tracker, out) -> int:  # fmt: skip
    """The error, the LQR's demand and the momentum feed-forward into the block (``DcmTracker.
    feedback`` and ``feedforward``); 0, or NEED_FADE. ``state``, ``zmp``: where the row's
    desired state (plane, [COM, DCM]) and ZMP reference are in the plan's block ``plan``."""
    preview = (flags & PREVIEW) != 0
    for i in range(2):
        e0 = out[COM_ESTIMATE + i] - plan[state + 2 * i]
        e1 = out[DCM_ESTIMATE + i] - plan[state + 2 * i + 1]
        if preview:
            e0 = e0 - shift[k, i, 0]
            e1 = e1 - shift[k, i, 1]
        out[ERROR + 2 * i] = e0
        out[ERROR + 2 * i + 1] = e1
        correction = 0.0
        if cfg[C_FEEDBACK] != 0.0:
            kk, integral = C_K, tracker[T_INTEGRAL + i]
            correction = -fma(integral, cfg[kk + 2], fma(e0, cfg[kk], e1 * cfg[kk + 1]))
        out[DEMAND + i] = plan[zmp + i] + correction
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
def _command(flags: int, outside: bool, cfg, state: int, last: int, offset, tracker,
             plan, out) -> None:  # fmt: skip
    """Integrate the DCM error (not while clipped) and command the next [COM; DCM] (``DcmTracker
    .integrate`` and ``command``): the CMP and the command (state, plane) into ``tracker``, the
    command into the block. ``state``: where the row's desired state is in the plan's block,
    ``last``: where its last row's is."""
    feedback = cfg[C_FEEDBACK] != 0.0
    if feedback and cfg[C_INTEGRATOR] != 0.0 and not outside:
        dt = cfg[C_DT]
        tracker[T_INTEGRAL] = tracker[T_INTEGRAL] + dt * out[ERROR + 1]
        tracker[T_INTEGRAL + 1] = tracker[T_INTEGRAL + 1] + dt * out[ERROR + 3]
    for j in range(2):
        tracker[T_CMP + j] = out[DESIRED + j] - offset[j]
    command = T_COMMAND  # (state, plane): [COM; DCM] of each plane
    if not feedback:  # the plan's next row, replayed (the caller has sampled it)
        nxt = min(state + 4, last)
        for j in range(2):
            tracker[command + j] = plan[nxt + 2 * j]
            tracker[command + 2 + j] = plan[nxt + 2 * j + 1]
    else:
        sync, ad, bd = cfg[C_SYNC], C_AD, C_BD
        for j in range(2):
            c, d = out[COM_ESTIMATE + j], out[DCM_ESTIMATE + j]
            if (flags & HAS_COMMAND) != 0:
                sc, sd = tracker[command + j], tracker[command + 2 + j]
            else:
                sc, sd = c, d
            s0 = sc + sync * (c - sc)
            s1 = sd + sync * (d - sd)
            cmp = tracker[T_CMP + j]
            tracker[command + j] = fma(cfg[ad + 1], s1, cfg[ad] * s0) + cfg[bd] * cmp
            tracker[command + 2 + j] = fma(cfg[ad + 3], s1, cfg[ad + 2] * s0) + cfg[bd + 1] * cmp
    omega = cfg[C_OMEGA]
    for j in range(2):
        out[COM_DESIRED + j] = tracker[command + j]
        out[COM_VELOCITY + j] = omega * (tracker[command + 2 + j] - tracker[command + j])


@inline
def _references(flags: int, k: int, n: int, row: int, plan, shift, out) -> None:
    """The row's references, feet and headings into the block (the preview's shifts added)."""
    preview = (flags & PREVIEW) != 0
    state, zmp = n * P_STATE + 4 * row, n * P_ZMP + 2 * row
    for i in range(2):
        out[ZMP_REFERENCE + i] = plan[zmp + i]
        com, dcm = plan[state + 2 * i], plan[state + 2 * i + 1]
        out[COM_REFERENCE + i] = com + shift[k, i, 0] if preview else com
        out[DCM_REFERENCE + i] = dcm + shift[k, i, 1] if preview else dcm
        out[DCM_PREVIEW + i] = shift[k, i, 1] if preview else 0.0
    for i in range(3):
        out[LEFT_FOOT + i] = plan[n * P_LEFT + 3 * row + i]
        out[RIGHT_FOOT + i] = plan[n * P_RIGHT + 3 * row + i]
    out[YAWS] = plan[n * P_LEFT_YAW + row]
    out[YAWS + 1] = plan[n * P_RIGHT_YAW + row]
    out[YAWS + 2] = plan[n * P_BASE_YAW + row]


@inline
def _walking_state(side: int, tick: int, ints) -> int:
    """The tick's walking state (``PhaseSchedule.state``): a stance by its swing side, else
    double support or standing by the phase (``I_DOUBLE_FROM``)."""
    if side > 0:
        return RIGHT_STANCE
    if side < 0:
        return LEFT_STANCE
    return DOUBLE_SUPPORT if tick >= ints[I_DOUBLE_FROM] else STANDING


@kernel
def control_tick(flags: int, tick: int, inside: int, fade: float, com, dcm, zmp, offset,
                 expected, out, ints, cfg, steady, x, plan, swing_side, shift, planned, edges,
                 tracker) -> int:  # fmt: skip
    """One control tick's arithmetic (see the module docstring) into the block ``out``.

    Args:
        flags: the bits above (ESTIMATE, FAST, TRACK, ...).
        tick: the tick; its plan row and preview tick come from ``ints``.
        inside: -1, or whether the demand is inside the support polygon (1 or 0: NEED_CONTAINS's
            answer), or CLIPPED_GIVEN: outside, and the block's DESIRED is its closest point.
        fade: NaN, or the feed-forward's fade (NEED_FADE's answer).
        com, dcm, zmp, offset: the measured COM, DCM, ZMP and ZMP offset [m], (2,) each.
        expected: the offset the commanded motion will make [m], (2,) (EXPECTED).
        out: the block, written (the offsets above); without ESTIMATE it holds the estimate.
        ints: what the caller knows of the tick's phase and plan (``I_*``).
        cfg: the constants (``C_*``) and the support polygon's soles (``C_KEY``).
        steady, x: the steady filters' F, H, K, B (4, 2, 2) and their state (ESTIMATE).
        plan, swing_side: the plan's block (``Plan.block``) and its swing sides.
        shift, planned: the momentum preview's shifts (n, 2, 2) and offsets (n, 2) [m].
        edges: the support polygon's half-planes (m, 3) (``SupportPolygon``).
        tracker: the tracker's state (``T_*``), updated in place.

    Returns:
        A done tick's code (``decode``), ESTIMATED, or a NEED_* code.
    """
    n, row = ints[I_ROWS], tick - ints[I_PLAN_FIRST]
    if (flags & FAST) != 0 and not (
        ints[I_FIRST] < tick < ints[I_END] and ints[I_SAMPLED_FIRST] <= row < ints[I_SAMPLED_END]
    ):
        return NEED_SLOW
    k = min(tick + ints[I_SHIFT], ints[I_CAP]) if (flags & PREVIEW) != 0 else 0
    if (flags & ESTIMATE) != 0:
        measured = (flags & MEASURED_INPUT) != 0
        u0 = zmp[0] - offset[0] if measured else tracker[T_CMP]
        u1 = zmp[1] - offset[1] if measured else tracker[T_CMP + 1]
        _steady_step(steady, x, u0, u1, com, dcm, out)
    if (flags & TRACK) == 0:
        return ESTIMATED
    side = swing_side[row]
    if not _same_support(cfg, side, plan, n, row):
        return NEED_POLYGON
    state, zmp_row = n * P_STATE + 4 * row, n * P_ZMP + 2 * row
    if _demand(flags, fade, cfg, state, zmp_row, k, plan, shift, expected, planned, tracker,
               out) == NEED_FADE:  # fmt: skip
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
    last = n * P_STATE + 4 * (n - 1)
    _command(flags, outside, cfg, state, last, offset, tracker, plan, out)
    _references(flags, k, n, row, plan, shift, out)
    return (1 if outside else 0) + 2 * _walking_state(side, tick, ints) + 8 * (side + 1)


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

"""The stabilizer's per-tick arithmetic, compiled (``walker.jit.kernel``).

Each kernel does a group of the steps of ``walker.fullbody.stabilizer``'s docstring on arrays
the stabilizer allocates once, in the same floating-point operations and in the same order as
the float and NumPy expressions they stand for, so a walk logs the same bits with or without
numba (``WALKER_NO_JIT=1`` runs these functions as Python). ``min`` and ``max`` are spelled out
(``_least``, ``_most`` as Python's builtins choose, ``_np_least``, ``_np_most`` as NumPy's
``minimum``, ``maximum`` and ``clip`` do), so that ties and signed zeros come out as they did.

OpenBLAS forms the products NumPy hands it with fused multiply-adds in an order of its own (a
Jacobian's in an order that changes with the column's place in its SIMD blocks), which a loop
here would not reproduce. So a 2-D rotation times a vector (a turned sole's CoP target and
tilt) stays a NumPy call between the kernels, and a sole Jacobian's transpose times a wrench
is BLAS's own ``dgemv`` in ``leg_commands`` (``walker.kinematics.lapack.gemv_into``: the
routine and operands of numpy's ``J.T.dot(f)``). The ankle axes (two or more rows) times a
foot's moment, also in ``leg_commands``, is written out: ``dgemv`` forms each row's three
terms as ``fma(a2, m2, fma(a0, m0, a1 m1))`` (``walker.fma``) added to its zeroed output, and
the kernel does the same (the tests check it against NumPy, signed zeros included).

The feet are indexed 0 (left, the planner's side +1) and 1 (right, side -1). Joint index sets
come as rows of one table (``index_table``), each row padded with -1. The arguments come in
order: this tick's inputs first, then the arrays that persist. The stabilizer's own per-tick
arrays are blocks of two tables (``new_state``: floats and ints), which the support kernels take
whole and index by the rows ``state_views`` names (numba unboxes each array argument of a
call, 0.1 to 0.2 us apiece: two tables instead of eighteen arrays; and an entry read by its row
compiles to less than a view sliced in the kernel).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from walker.fma import fma
from walker.jit import inline, kernel
from walker.kinematics.lapack import gemv_into

__all__ = [
    "PARAMS",
    "DIFFERENCE_PARAMS",
    "ANKLES",
    "UPPER",
    "LEGS",
    "POSTURE",
    "BODY",
    "DECAY",
    "CORRECT",
    "HOLD",
    "MOMENTUM_KEPT",
    "MOMENTUM_NONE",
    "MOMENTUM_GIVEN",
    "new_params",
    "named",
    "index_table",
    "new_state",
    "state_views",
    "new_joint_table",
    "joint_views",
    "force_difference",
    "contact_and_distribution",
    "torques_and_targets",
    "support",
    "world_modes",
    "joint_targets",
    "leg_commands",
]

# Step 4's constants (``ForceDifferenceControl``), read at the indices ``D_*`` below
DIFFERENCE_PARAMS = np.dtype([
    ("gain", "f8"),  # [m / (N s)] dfz_gain
    ("limit", "f8"),  # [m] dfz_limit
    ("leak_time", "f8"),  # [s]
    ("release_time", "f8"),  # [s]
    ("filtered", "f8"),  # dfz_filter_time > 0
    ("blend", "f8"),  # the share of a new error the filtered one takes a tick
    ("dt", "f8"),  # [s]
])  # fmt: skip

# The stabilizer's constants (``walker.fullbody.stabilizer._kernel_params`` fills them): one
# float64 array for all of them (``new_params``), read by the kernels at the indices ``P_*``
# below, which ``PARAMS`` names (``named``). One argument where numba's dispatch costs about
# 0.1 to 0.2 us an array, and a plain array, where a record array's costs several times that; flags
# and tick counts are whole floats, exactly the integers they stand for.
PARAMS = np.dtype([
    ("f_low", "f8"),  # [N] contact force below which a foot has weight 0
    ("f_span", "f8"),  # [N] from there to weight 1
    ("latch_contact", "f8"),  # a support foot's weight only rises until lift-off
    ("latch_ticks", "f8"),  # ticks after touch-down at which a stance sole is latched
    ("ramp_ticks", "f8"),  # ticks over which its target goes from the plan's to the latch
    ("heading", "f8"),  # heading tracking: CoP bounds and tilt in the sole's own frame
    ("cop_half", "f8", (2, 2)),  # [m] per foot, half length and width less the CoP margin
    ("tilt_stiffness", "f8"),  # [N m / rad] sole_tilt_stiffness
    ("torso_on", "f8"),  # torso_time_constant > 0
    ("torso_rate", "f8"),  # dt / torso_time_constant
    ("weight", "f8"),  # [N] m g
    ("swing_ankle_stiffness", "f8"),  # [N m / rad]
    ("swing_leg_stiffness", "f8"),  # of the servo gains
    ("share_stiffness", "f8"),
    ("latch_leg_stiffness", "f8"),
    ("loaded_release", "f8"),  # a loaded leg's world offset's factor a tick
    ("dt", "f8"),  # [s] the control period
    ("dcm_low", "f8"),  # [m] swing_world_dcm: the DCM errors over which a free foot's
    ("dcm_high", "f8"),  # [m] correction stops and lets go (none at dcm_high <= 0)
    ("world_release", "f8"),  # [s] swing_world_release
    ("world_rate", "f8"),  # a swinging foot's share of its step a tick
    ("landed_rate", "f8"),  # the same for a foot put down but off the floor
    ("world_on", "f8"),  # swing_world_time > 0: the legs' world correction runs
    ("com_height", "f8"),  # [m] the IK's COM height above the soles (the LIPM's, step 7)
    ("momentum_scale", "f8"),  # [1 / (N s)] 1 / (dt m g): a momentum change's ZMP offset [m]
    # step 4's (``DIFFERENCE_PARAMS``: the force difference control's own), for the support
    # kernels, which read them from here rather than take a second array
    ("difference", "f8", (DIFFERENCE_PARAMS.itemsize // 8,)),
])  # fmt: skip


def _indices(dtype: np.dtype) -> tuple[int, ...]:
    """Each field's index in the float64 array that ``dtype`` names (its first entry)."""
    return tuple(dtype.fields[name][1] // 8 for name in dtype.names)


def new_params(dtype: np.dtype = PARAMS) -> NDArray[np.float64]:
    """Constants the kernels read (``PARAMS`` or ``DIFFERENCE_PARAMS``), zero: a float64
    array, an entry per number (four for ``cop_half``)."""
    return np.zeros(dtype.itemsize // 8)


def named(params: NDArray[np.float64], dtype: np.dtype = PARAMS) -> np.void:
    """The constants ``params`` as a record of ``dtype``'s fields (a view: writing a field
    writes the array)."""
    return params.view(dtype)[0]


(
    P_F_LOW, P_F_SPAN, P_LATCH_CONTACT, P_LATCH_TICKS, P_RAMP_TICKS, P_HEADING, P_COP_HALF,
    P_TILT_STIFFNESS, P_TORSO_ON, P_TORSO_RATE, P_WEIGHT, P_SWING_ANKLE_STIFFNESS,
    P_SWING_LEG_STIFFNESS, P_SHARE_STIFFNESS, P_LATCH_LEG_STIFFNESS, P_LOADED_RELEASE, P_DT,
    P_DCM_LOW, P_DCM_HIGH, P_WORLD_RELEASE, P_WORLD_RATE, P_LANDED_RATE, P_WORLD_ON,
    P_COM_HEIGHT, P_MOMENTUM_SCALE, P_DIFFERENCE,
) = _indices(PARAMS)  # fmt: skip
P_DIFFERENCE_END = P_DIFFERENCE + DIFFERENCE_PARAMS.itemsize // 8
(
    D_GAIN, D_LIMIT, D_LEAK_TIME, D_RELEASE_TIME, D_FILTERED, D_BLEND, D_DT,
) = _indices(DIFFERENCE_PARAMS)  # fmt: skip

# rows of the joint index table: per foot (left, right) its ankle joints, its hips and knee,
# its whole leg; then the joints outside the legs, and every joint but the ankles
ANKLES, UPPER, LEGS, POSTURE, BODY = 0, 2, 4, 6, 7

# what a leg's world correction does this tick (``LegWorldCorrection``)
DECAY, CORRECT, HOLD = 0, 1, 2

# The rows of the stabilizer's float table (``new_state``: three columns), per foot (left,
# right) where an array has two rows. A pair is the first two entries of one row: the contact
# weights (latched, and as measured this tick), the plan's shares of the load, step 5's tilt
# correction [rad], step 4's state (dz [m], the filtered error [N])
ROW_WEIGHTS, ROW_CONTACT, ROW_SHARE, ROW_TILT_CORRECTION, ROW_DIFFERENCE = 0, 1, 2, 3, 4
# two rows of three: each latched stance sole's position [m], the measured sole centres [m],
# the loaded feet's ankle moments (before the axes) [N m], the IK's sole targets [m]
ROW_HELD, ROW_SOLES, ROW_MOMENTS, ROW_FEET = 5, 7, 9, 11
# two rows of two: the soles' roll and pitch [rad], the CoP targets [m], with heading tracking
# the CoP offsets in the soles' frames [m]
ROW_TILT, ROW_COPS, ROW_LOCAL = 13, 15, 17
ROW_TORSO = 19  # three rows: the IK's torso target
ROW_WRENCHES = 22  # four rows, read as two of six: the planned ground wrenches [N, N m]
# step 6's world correction this tick (``world_modes``): the DCM fade and the free feet's
# release factor (a pair), and the share of its Gauss-Newton step each leg takes
ROW_WORLD, ROW_RATES = 26, 27
# the expected ZMP offset's filter (``MomentumOffset``'s state, ``joint_targets``'): the last
# commanded angular momentum [N m s], the last three ticks' raw offsets (oldest first, x y) and
# the filtered offset [m] (a pair: the array the controller reads)
ROW_MOMENTUM, ROW_RECENT, ROW_EXPECTED = 28, 29, 32
STATE_ROWS = 33
# the rows of the int table (two columns): ticks since each touch-down, whether each stance
# sole is latched, whether it was latched this tick, each leg's world correction mode; whether
# the filter holds a last momentum (its first entry)
TICK_STANCE, TICK_HELD_ON, TICK_LATCHED, TICK_MODES, TICK_MOMENTUM = 0, 1, 2, 3, 4
TICK_ROWS = 5
# what the tick hands the filter (``joint_targets``' ``momentum_mode``): nothing (the IK
# refused the tick), no momentum (the commanded motion has none yet), a momentum
MOMENTUM_KEPT, MOMENTUM_NONE, MOMENTUM_GIVEN = 0, 1, 2
# The rows of the stabilizer's joint table (``new_joint_table``: a column per joint): the
# joints' lower and upper limits [rad], the command's accelerations [rad/s^2], the swing leg's
# (step 7's inertia), then per leg (left, right) its world offsets [rad] and this tick's
# Gauss-Newton steps [rad], in the order of its joints (padded with zeros); then the last
# tick's joint targets [rad] and their velocity [rad/s], which ``joint_targets`` ramps from
# (kept here rather than passed: numba unboxes each array argument of a call)
JOINT_LOWER, JOINT_UPPER, JOINT_QDD, JOINT_ACCEL, JOINT_OFFSETS, JOINT_STEPS = 0, 1, 2, 3, 4, 6
JOINT_PREVIOUS = 8  # two rows: the last tick's targets, their velocity
JOINT_ROWS = 10


def index_table(rows: Sequence[Sequence[int]]) -> NDArray[np.int64]:
    """The joint index sets as one int64 table, a row each, padded with -1."""
    width = max(1, max(len(r) for r in rows))
    table = np.full((len(rows), width), -1, dtype=np.int64)
    for k, row in enumerate(rows):
        table[k, : len(row)] = row
    return table


def new_state() -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The stabilizer's per-tick tables, zero: floats (``STATE_ROWS`` x 3) and ints
    (``TICK_ROWS`` x 2)."""
    return np.zeros((STATE_ROWS, 3)), np.zeros((TICK_ROWS, 2), dtype=np.int64)


def state_views(state: NDArray[np.float64], ticks: NDArray[np.int64]) -> dict[str, NDArray]:
    """The arrays of the two tables by name, views as the kernels slice them."""
    return {
        "weights": state[ROW_WEIGHTS, :2], "contact": state[ROW_CONTACT, :2],
        "share": state[ROW_SHARE, :2], "tilt_correction": state[ROW_TILT_CORRECTION, :2],
        "difference": state[ROW_DIFFERENCE, :2], "held": state[ROW_HELD : ROW_HELD + 2],
        "soles": state[ROW_SOLES : ROW_SOLES + 2], "moments": state[ROW_MOMENTS : ROW_MOMENTS + 2],
        "feet": state[ROW_FEET : ROW_FEET + 2], "tilt": state[ROW_TILT : ROW_TILT + 2, :2],
        "cops": state[ROW_COPS : ROW_COPS + 2, :2], "local": state[ROW_LOCAL : ROW_LOCAL + 2, :2],
        "torso": state[ROW_TORSO : ROW_TORSO + 3],
        "wrenches": state[ROW_WRENCHES : ROW_WRENCHES + 4].reshape(2, 6),
        "fade": state[ROW_WORLD, :2], "rates": state[ROW_RATES, :2],
        "momentum": state[ROW_MOMENTUM], "recent": state[ROW_RECENT : ROW_RECENT + 3, :2],
        "expected": state[ROW_EXPECTED, :2],
        "stance_ticks": ticks[TICK_STANCE], "held_on": ticks[TICK_HELD_ON],
        "latched": ticks[TICK_LATCHED], "modes": ticks[TICK_MODES],
        "momentum_held": ticks[TICK_MOMENTUM, :1],
    }  # fmt: skip


def new_joint_table(joints: int) -> NDArray[np.float64]:
    """The stabilizer's joint table, zero (``JOINT_ROWS`` x ``joints``)."""
    return np.zeros((JOINT_ROWS, joints))


def joint_views(table: NDArray[np.float64], width: int) -> dict[str, NDArray[np.float64]]:
    """The arrays of the joint table by name (views); the legs' rows ``width`` joints wide."""
    return {
        "limits": table[JOINT_LOWER : JOINT_UPPER + 1], "qdd": table[JOINT_QDD],
        "accel": table[JOINT_ACCEL], "offsets": table[JOINT_OFFSETS : JOINT_OFFSETS + 2, :width],
        "steps": table[JOINT_STEPS : JOINT_STEPS + 2, :width],
        "previous": table[JOINT_PREVIOUS : JOINT_PREVIOUS + 2],
    }  # fmt: skip


@kernel
def _least(a: float, b: float) -> float:
    """``min(a, b)``: ``b`` only if it is smaller."""
    return b if b < a else a


@kernel
def _most(a: float, b: float) -> float:
    """``max(a, b)``: ``b`` only if it is larger."""
    return b if b > a else a


@kernel
def _np_least(a: float, b: float) -> float:
    """``np.minimum(a, b)``: ``a`` unless ``b`` is smaller (NaN ``a`` wins)."""
    return a if (a <= b or a != a) else b


@kernel
def _np_most(a: float, b: float) -> float:
    """``np.maximum(a, b)``: ``a`` unless ``b`` is larger (NaN ``a`` wins)."""
    return a if (a >= b or a != a) else b


@kernel
def force_difference(
    params: NDArray, state: NDArray[np.float64], double_support: bool, alpha: float,
    fz_left: float, fz_right: float,
) -> float:  # fmt: skip
    """Step 4 for one tick: ``state`` (dz [m], the filtered error [N]) updated; returns dz."""
    p = params
    dz = state[0]
    if double_support:
        want = (2.0 * alpha - 1.0) * (fz_left + fz_right)
        got = fz_left - fz_right
        error = got - want
        if p[D_FILTERED]:
            error = state[1] + p[D_BLEND] * (error - state[1])
        state[1] = error
        dz += p[D_DT] * (p[D_GAIN] * error - dz / p[D_LEAK_TIME])
    else:  # single support: the height difference returns to zero
        dz -= p[D_DT] * dz / p[D_RELEASE_TIME]
        state[1] = 0.0
    dz = _least(_most(dz, -p[D_LIMIT]), p[D_LIMIT])
    state[0] = dz
    return dz


_force_difference = inline(force_difference.py_func)  # compiled into torques_and_targets


@kernel
def contact_and_distribution(
    swing: int, force: NDArray[np.float64],
    left_position: NDArray[np.float64], right_position: NDArray[np.float64],
    left_rotation: NDArray[np.float64], right_rotation: NDArray[np.float64],
    zmp: NDArray[np.float64], dcm_estimate: NDArray[np.float64],
    dcm_reference: NDArray[np.float64], params: NDArray, state: NDArray[np.float64],
    ticks: NDArray[np.int64],
) -> float:  # fmt: skip
    """Steps 1 and 2: the contact weights (latched, and as measured: ``weights``, ``contact``),
    each stance sole latched ``latch_ticks`` after touch-down (``held``, ``held_on``; ``latched``
    marks a latch this tick), the soles' positions and flat tilt (``soles``, ``tilt``: roll and
    pitch, world axes) and the CoP targets (``cops``; with heading tracking, the clipped offset in
    the sole's frame, ``local``, for the caller to turn back), in the tables ``state`` and
    ``ticks`` (``state_views``); with step 6's world correction on, what it does this tick
    (``fade``, ``modes``, ``rates``: ``world_modes``, from the DCM's estimate and reference
    [m]). Returns the weighted load [N]."""
    p = params
    for i in range(2):
        position = left_position if i == 0 else right_position
        rotation = left_rotation if i == 0 else right_rotation
        for e in range(3):
            state[ROW_SOLES + i, e] = position[e]
        state[ROW_TILT + i, 0] = rotation[2, 1]
        state[ROW_TILT + i, 1] = -rotation[2, 0]
        ticks[TICK_LATCHED, i] = 0
        if swing == 1 - 2 * i:  # the swing foot: no weight, no latch
            ticks[TICK_STANCE, i] = 0
            ticks[TICK_HELD_ON, i] = 0
            state[ROW_WEIGHTS, i] = 0.0
            state[ROW_CONTACT, i] = 0.0
            continue
        ticks[TICK_STANCE, i] += 1
        if ticks[TICK_HELD_ON, i] == 0 and ticks[TICK_STANCE, i] >= p[P_LATCH_TICKS]:
            state[ROW_HELD + i, 0] = position[0]
            state[ROW_HELD + i, 1] = position[1]
            state[ROW_HELD + i, 2] = 0.0
            ticks[TICK_HELD_ON, i] = 1
            ticks[TICK_LATCHED, i] = 1
        measured = _least(_most((force[i, 2] - p[P_F_LOW]) / p[P_F_SPAN], 0.0), 1.0)
        state[ROW_WEIGHTS, i] = (
            _most(state[ROW_WEIGHTS, i], measured) if p[P_LATCH_CONTACT] else measured
        )
        state[ROW_CONTACT, i] = measured
    if p[P_WORLD_ON]:  # 6.: the DCM fade, each leg's mode and the share of its step it takes
        world = _world_modes(swing, dcm_estimate, dcm_reference, force, ticks[TICK_STANCE], params)
        state[ROW_WORLD, 0], state[ROW_WORLD, 1] = world[0], world[1]
        ticks[TICK_MODES, 0], ticks[TICK_MODES, 1] = world[2], world[3]
        state[ROW_RATES, 0], state[ROW_RATES, 1] = world[4], world[5]
    # 2. one CoP offset from the load-weighted centre of the sole centres
    load_left = state[ROW_WEIGHTS, 0] * _np_most(force[0, 2], 0.0)
    load_right = state[ROW_WEIGHTS, 1] * _np_most(force[1, 2], 0.0)
    total = load_left + load_right
    if total > 0:
        nominal_x = (load_left * state[ROW_SOLES, 0] + load_right * state[ROW_SOLES + 1, 0]) / total
        nominal_y = (load_left * state[ROW_SOLES, 1] + load_right * state[ROW_SOLES + 1, 1]) / total
    else:  # the mean of the two
        nominal_x = (state[ROW_SOLES, 0] + state[ROW_SOLES + 1, 0]) / 2.0
        nominal_y = (state[ROW_SOLES, 1] + state[ROW_SOLES + 1, 1]) / 2.0
    ox, oy = zmp[0] - nominal_x, zmp[1] - nominal_y
    for i in range(2):
        hx, hy = p[P_COP_HALF + 2 * i], p[P_COP_HALF + 2 * i + 1]
        if p[P_HEADING]:  # clipped in the sole's frame: turn.T @ offset
            rotation = left_rotation if i == 0 else right_rotation
            yaw = math.atan2(rotation[1, 0], rotation[0, 0])
            c, s = math.cos(yaw), math.sin(yaw)
            state[ROW_LOCAL + i, 0] = _np_least(_np_most(c * ox + s * oy, -hx), hx)
            state[ROW_LOCAL + i, 1] = _np_least(_np_most(-s * ox + c * oy, -hy), hy)
        else:
            state[ROW_COPS + i, 0] = state[ROW_SOLES + i, 0] + _least(_most(ox, -hx), hx)
            state[ROW_COPS + i, 1] = state[ROW_SOLES + i, 1] + _least(_most(oy, -hy), hy)
    return total


@kernel
def torques_and_targets(
    swing: int, total: float, force: NDArray[np.float64], left_ankle: NDArray[np.float64],
    right_ankle: NDArray[np.float64], zmp: NDArray[np.float64],
    com_desired: NDArray[np.float64], left_foot: NDArray[np.float64],
    right_foot: NDArray[np.float64], base_rotation: NDArray[np.float64],
    params: NDArray, state: NDArray[np.float64], ticks: NDArray[np.int64],
) -> float:  # fmt: skip
    """Step 3's moments, the plan's shares, step 4, the soles' targets, step 5 and step 7's
    planned wrenches, in the tables ``state`` and ``ticks`` (``state_views``). Fills ``moments``
    (each loaded foot's ``F x (c - a)`` less the tilt term, ``a`` its ankle point: its ankle
    torques are the joint axes times it), ``share``, ``feet`` (the IK's sole targets),
    ``tilt_correction`` and ``torso`` (when on), ``wrenches`` (of the feet with a share), and
    step 4's ``difference`` (its constants the ``difference`` block of ``params``). Returns the
    height difference dz [m]."""
    p = params
    k = p[P_TILT_STIFFNESS]
    for i in range(2):  # 3.
        if state[ROW_WEIGHTS, i] == 0.0:
            continue
        ankle = left_ankle if i == 0 else right_ankle
        lx, ly = state[ROW_COPS + i, 0] - ankle[0], state[ROW_COPS + i, 1] - ankle[1]
        lz = state[ROW_SOLES + i, 2] - ankle[2]
        fx, fy, fz = force[i, 0], force[i, 1], force[i, 2]
        state[ROW_MOMENTS + i, 0] = (fy * lz - fz * ly) - k * state[ROW_TILT + i, 0]
        state[ROW_MOMENTS + i, 1] = (fz * lx - fx * lz) - k * state[ROW_TILT + i, 1]
        state[ROW_MOMENTS + i, 2] = fx * ly - fy * lx
    alpha = 0.0  # the plan's share of the left foot in double support
    if swing == 0:  # where the desired ZMP projects on the segment between the sole centres
        ax = state[ROW_SOLES, 0] - state[ROW_SOLES + 1, 0]
        ay = state[ROW_SOLES, 1] - state[ROW_SOLES + 1, 1]
        along = (zmp[0] - state[ROW_SOLES + 1, 0]) * ax + (zmp[1] - state[ROW_SOLES + 1, 1]) * ay
        alpha = _least(_most(along / (ax * ax + ay * ay), 0.0), 1.0)
        state[ROW_SHARE, 0], state[ROW_SHARE, 1] = alpha, 1.0 - alpha
    else:
        state[ROW_SHARE, 0] = 1.0 if swing == -1 else 0.0
        state[ROW_SHARE, 1] = 1.0 if swing == 1 else 0.0
    dz = _force_difference(  # 4.
        params[P_DIFFERENCE:P_DIFFERENCE_END], state[ROW_DIFFERENCE], swing == 0 and total > 0,
        alpha, force[0, 2], force[1, 2],
    )  # fmt: skip
    ramp = p[P_RAMP_TICKS]
    for i in range(2):  # the soles' targets
        foot = left_foot if i == 0 else right_foot
        if ticks[TICK_HELD_ON, i] == 0:
            for e in range(3):
                state[ROW_FEET + i, e] = foot[e]
            continue
        since = ticks[TICK_STANCE, i] - p[P_LATCH_TICKS]  # ticks since the latch
        lift = (0.5 * (1 - 2 * i)) * dz
        for e in range(3):
            target = state[ROW_HELD + i, e]
            if since < ramp:  # from the plan's landing to it, in equal steps
                target = foot[e] + (since + 1) / (ramp + 1) * (target - foot[e])
            state[ROW_FEET + i, e] = target + (lift if e == 2 else 0.0)
    if p[P_TORSO_ON]:  # 5.
        state[ROW_TILT_CORRECTION, 0] += p[P_TORSO_RATE] * base_rotation[2, 1]
        state[ROW_TILT_CORRECTION, 1] -= p[P_TORSO_RATE] * base_rotation[2, 0]
        roll, pitch = -state[ROW_TILT_CORRECTION, 0], -state[ROW_TILT_CORRECTION, 1]
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        r = ROW_TORSO
        state[r, 0], state[r, 1], state[r, 2] = cp, sp * sr, sp * cr
        state[r + 1, 0], state[r + 1, 1], state[r + 1, 2] = 0.0, cr, -sr
        state[r + 2, 0], state[r + 2, 1], state[r + 2, 2] = -sp, cp * sr, cp * cr
    weight = p[P_WEIGHT]  # 7.'s wrenches: the LIPM's ground force at each CoP target
    scale = weight / p[P_COM_HEIGHT]
    lean_x, lean_y = (com_desired[0] - zmp[0]) * scale, (com_desired[1] - zmp[1]) * scale
    for i in range(2):
        part = state[ROW_SHARE, i]
        if part > 0.0:
            fx, fy, fz = part * lean_x, part * lean_y, part * weight
            ax = state[ROW_COPS + i, 0] - state[ROW_SOLES + i, 0]  # the arm, in the floor
            ay = state[ROW_COPS + i, 1] - state[ROW_SOLES + i, 1]
            force_row, moment_row = ROW_WRENCHES + 2 * i, ROW_WRENCHES + 2 * i + 1
            state[force_row, 0], state[force_row, 1], state[force_row, 2] = fx, fy, fz
            state[moment_row, 0], state[moment_row, 1] = ay * fz, -ax * fz
            state[moment_row, 2] = ax * fy - ay * fx
    return dz


# the two compiled into ``support`` itself: a call between kernels passes each array's
# reference count and struct, which for their two dozen arrays cost what the dispatch saved
_contact_and_distribution = inline(contact_and_distribution.py_func)
_torques_and_targets = inline(torques_and_targets.py_func)


@kernel
def support(
    swing: int, force: NDArray[np.float64], zmp: NDArray[np.float64],
    com_desired: NDArray[np.float64], left_foot: NDArray[np.float64],
    right_foot: NDArray[np.float64], base_rotation: NDArray[np.float64],
    dcm_estimate: NDArray[np.float64], dcm_reference: NDArray[np.float64],
    left_position: NDArray[np.float64], right_position: NDArray[np.float64],
    left_rotation: NDArray[np.float64], right_rotation: NDArray[np.float64],
    left_ankle: NDArray[np.float64], right_ankle: NDArray[np.float64], params: NDArray,
    state: NDArray[np.float64], ticks: NDArray[np.int64],
) -> float:  # fmt: skip
    """Steps 1 to 5 in one call without heading tracking (the CoP targets need no product
    between the two): ``contact_and_distribution`` then ``torques_and_targets``, the ankle
    points of the feet that may carry load read beforehand. The tick's sensor readings and
    command come first, then the arrays that persist (the measured soles' and ankles'
    placements, views of the measured kinematics' data, and the stabilizer's). Returns dz [m]."""
    total = _contact_and_distribution(
        swing, force, left_position, right_position, left_rotation, right_rotation, zmp,
        dcm_estimate, dcm_reference, params, state, ticks,
    )  # fmt: skip
    return _torques_and_targets(
        swing, total, force, left_ankle, right_ankle, zmp, com_desired, left_foot, right_foot,
        base_rotation, params, state, ticks,
    )  # fmt: skip


@kernel
def world_modes(
    swing: int, dcm_estimate: NDArray[np.float64], dcm_reference: NDArray[np.float64],
    force: NDArray[np.float64], stance_ticks: NDArray[np.int64], params: NDArray,
) -> tuple[float, float, int, int, float, float]:  # fmt: skip
    """What step 6's world correction does this tick (``LegWorldCorrection.prepare``): the DCM
    fade (1 near the plan, 0 past ``dcm_high``; ``fade_out`` of the error's norm), the free
    feet's release factor, and per leg (left, right) its mode and the share of its
    Gauss-Newton step it takes (0 unless it corrects and the fade is on)."""
    p = params
    fade = 1.0
    high = p[P_DCM_HIGH]
    if high > 0:  # a pushed robot's swing foot follows its body
        mx, my = dcm_estimate[0] - dcm_reference[0], dcm_estimate[1] - dcm_reference[1]
        error = math.sqrt(mx * mx + my * my)
        fade = _least(1.0, _most(0.0, (high - error) / (high - p[P_DCM_LOW])))
    free_release = _most(0.0, 1.0 - (1.0 - fade) * p[P_DT] / p[P_WORLD_RELEASE])
    left_mode, right_mode, left_rate, right_rate = DECAY, DECAY, 0.0, 0.0
    for i in range(2):
        side = 1 - 2 * i
        off_floor = force[i, 2] < p[P_F_LOW]
        # in double support only the later of the two feet to become a support foot
        landing = stance_ticks[i] < stance_ticks[1 - i]
        if not (swing == side or (swing == 0 and off_floor and landing)):
            continue  # a loaded foot's leg returns to the IK's solution
        mode, rate = HOLD, 0.0  # a swing foot down early stays where it touched
        if off_floor:
            mode = CORRECT
            if fade > 0.0:
                rate = (p[P_WORLD_RATE] if swing == side else p[P_LANDED_RATE]) * fade
        if i == 0:
            left_mode, left_rate = mode, rate
        else:
            right_mode, right_rate = mode, rate
    return fade, free_release, left_mode, right_mode, left_rate, right_rate


_world_modes = inline(world_modes.py_func)  # compiled into contact_and_distribution itself


@kernel
def joint_targets(
    q_ik: NDArray[np.float64], has_qd_prev: bool, accel_leg: int,
    momentum: NDArray[np.float64], momentum_mode: int, out: NDArray[np.float64],
    params: NDArray, index: NDArray[np.int64], joints: NDArray[np.float64],
    state: NDArray[np.float64], ticks: NDArray[np.int64],
) -> None:  # fmt: skip
    """Step 6's expected ZMP offset, leg world correction and the command's ramp, in the rows
    of ``out`` and of the
    stabilizer's joint table ``joints`` (``joint_views``): ``q`` (``out[0]``) the IK's joints
    with each leg's offset (with the world correction on, ``offsets`` updated by the leg's
    mode, its rate times its row of ``steps`` and the releases: ``modes``, ``rates`` and
    ``fade`` of the tables ``state`` and ``ticks``), within ``limits`` (lower, upper per
    joint); ``qd`` (``out[1]``) its velocity from the last tick's targets over the tick,
    ``qdd`` its acceleration from their velocity (0 without one: ``has_qd_prev``), both rows
    of ``previous`` then this tick's ``q`` and ``qd``. With ``accel_leg`` >= 0, ``accel`` is
    ``qdd`` on that foot's hips and knee and 0 elsewhere (step 7's swing inertia). The offset:
    ``MomentumOffset.update``'s floats into ``expected`` (the tables' ``momentum``, ``recent``,
    ``momentum_held``) for ``momentum_mode`` ``MOMENTUM_GIVEN`` (the commanded angular
    ``momentum`` [N m s]), ``MOMENTUM_NONE`` (none: forget the last), ``MOMENTUM_KEPT``."""
    p = params
    # the expected ZMP offset (``MomentumOffset.update`` on ``momentum``, ``momentum_mode``)
    last = ROW_MOMENTUM
    if momentum_mode == MOMENTUM_NONE:  # the filter forgets its last momentum
        ticks[TICK_MOMENTUM, 0] = 0
    elif momentum_mode == MOMENTUM_GIVEN:
        if ticks[TICK_MOMENTUM, 0]:  # the rate over the tick, (-Ldot_y, Ldot_x) / (m g)
            scale, r = p[P_MOMENTUM_SCALE], ROW_RECENT
            rate_x = (momentum[0] - state[last, 0]) * scale
            rate_y = (momentum[1] - state[last, 1]) * scale
            for e in range(2):
                state[r, e], state[r + 1, e] = state[r + 1, e], state[r + 2, e]
            state[r + 2, 0], state[r + 2, 1] = -rate_y, rate_x
            for e in range(2):  # the middle one of the three (``stabilizer._median3``)
                a, b, c = state[r, e], state[r + 1, e], state[r + 2, e]
                low, high = (b if b < a else a), (b if b > a else a)
                middle = c if c < high else high
                state[ROW_EXPECTED, e] = middle if middle > low else low
        state[last, 0], state[last, 1], state[last, 2] = momentum[0], momentum[1], momentum[2]
        ticks[TICK_MOMENTUM, 0] = 1
    n = q_ik.shape[0]
    for j in range(n):
        out[0, j] = q_ik[j]
    if p[P_WORLD_ON]:
        fade, free_release = state[ROW_WORLD, 0], state[ROW_WORLD, 1]
        for i in range(2):
            mode, rate = ticks[TICK_MODES, i], state[ROW_RATES, i]
            for k in range(index.shape[1]):
                j = index[LEGS + i, k]
                if j < 0:
                    break
                offset = joints[JOINT_OFFSETS + i, k]
                if mode == DECAY:  # a loaded foot's leg returns to the IK's solution
                    offset *= p[P_LOADED_RELEASE]
                elif mode == CORRECT:  # a free foot off the floor goes to its world target
                    if fade > 0.0:
                        offset += rate * joints[JOINT_STEPS + i, k]
                    if fade < 1.0:  # and lets go of it as the DCM error grows
                        offset *= free_release
                joints[JOINT_OFFSETS + i, k] = offset
                target = q_ik[j] + offset
                if target < joints[JOINT_LOWER, j]:
                    target = joints[JOINT_LOWER, j]
                elif target > joints[JOINT_UPPER, j]:
                    target = joints[JOINT_UPPER, j]
                out[0, j] = target
    dt = p[P_DT]
    for j in range(n):
        out[1, j] = (out[0, j] - joints[JOINT_PREVIOUS, j]) / dt
        qd_prev = joints[JOINT_PREVIOUS + 1, j]
        joints[JOINT_QDD, j] = (out[1, j] - qd_prev) / dt if has_qd_prev else 0.0
        joints[JOINT_PREVIOUS, j], joints[JOINT_PREVIOUS + 1, j] = out[0, j], out[1, j]
    if accel_leg >= 0:
        for j in range(n):
            joints[JOINT_ACCEL, j] = 0.0
        for k in range(index.shape[1]):
            j = index[UPPER + accel_leg, k]
            if j < 0:
                break
            joints[JOINT_ACCEL, j] = joints[JOINT_QDD, j]


@kernel
def leg_commands(
    swing: int, feedforward: NDArray[np.float64], left_jacobian: NDArray[np.float64],
    right_jacobian: NDArray[np.float64], out: NDArray[np.float64], params: NDArray,
    index: NDArray[np.int64], servo_gains: NDArray[np.float64], fixed: bool,
    state: NDArray[np.float64], axes: NDArray[np.float64], generalized: NDArray[np.float64],
) -> None:  # fmt: skip
    """Steps 3 and 7's gains and torques, the rows of ``out``: ``kp``, ``kd`` from
    ``servo_gains`` (the servos' kp, kd, and the swing ankle's damping, per joint), ``tau`` the
    loaded ankles' torques (weight times ``e_j . m``: ankle joint ``j``'s world axis ``e_j``,
    rows 3 to 5 of column ``6 + j`` of ``axes`` (nv columns: the measured joint Jacobians'
    angular rows, ``MeasuredKinematics.axis_table``), read only for a loaded foot, times its
    ``moments`` row of ``state``) and the legs' feed-forward. ``fixed``: ``feedforward`` is the
    commanded motion's inverse dynamics; else it is the gravity (and swing inertia) torque, and
    each foot with a share carries its planned wrench (its ``wrenches`` row of ``state``)
    through its sole's Jacobian ``left_jacobian``, ``right_jacobian`` ((6, nv), C order, as
    Pinocchio's frame Jacobians come; read only for a foot with a share): ``J^T f`` into its row of
    ``generalized`` (2, nv), as numpy's ``J.T.dot(f)`` forms it (``dgemv``). The contact
    weights and the shares are rows of the stabilizer's ``state`` table."""
    kp, kd, tau = out[0], out[1], out[2]
    weights, contact, share = state[ROW_WEIGHTS], state[ROW_CONTACT], state[ROW_SHARE]
    for j in range(kp.shape[0]):
        kp[j] = servo_gains[0, j]
        kd[j] = servo_gains[1, j]
        tau[j] = 0.0
    for i in range(2):  # 3.
        if weights[i] != 0.0:
            row = ROW_MOMENTS + i
            mx, my, mz = state[row, 0], state[row, 1], state[row, 2]
            for k in range(index.shape[1]):
                j = index[ANKLES + i, k]
                if j < 0:
                    break
                ex, ey, ez = axes[3, 6 + j], axes[4, 6 + j], axes[5, 6 + j]
                # the axes times the moment as OpenBLAS's dgemv forms a row of two or more
                # (added to the zeroed output: a -0 comes out +0)
                torque = 0.0 + fma(ez, mz, fma(ex, mx, ey * my))
                tau[j] = weights[i] * torque
    if fixed:
        _fixed_legs(feedforward, kp, kd, tau, index, weights)
        return
    wrenches = state.reshape(-1)[3 * ROW_WRENCHES : 3 * ROW_WRENCHES + 12]
    for i in range(2):  # each foot's J^T f
        if share[i] > 0.0:
            jacobian = left_jacobian if i == 0 else right_jacobian
            # J C-ordered: its transpose is Fortran's (nv, 6), as numpy hands it to dgemv
            gemv_into(False, jacobian.T, wrenches[6 * i : 6 * i + 6], generalized[i])
    _scheduled_legs(
        swing, feedforward, generalized, kp, kd, tau, params, index, servo_gains, weights,
        contact, share,
    )  # fmt: skip


@inline
def _fixed_legs(
    feedforward: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64],
    tau: NDArray[np.float64], index: NDArray[np.int64], weights: NDArray[np.float64],
) -> None:  # fmt: skip
    """Step 7 on servos of fixed gains: every joint carries the inverse dynamics
    ``feedforward``, a free ankle as its servo (on the gains of its freedom), a loaded one as a
    torque source."""
    width = index.shape[1]
    for i in range(2):
        free = 1.0 - weights[i]
        for k in range(width):
            j = index[ANKLES + i, k]
            if j < 0:
                break
            kp[j] *= free
            kd[j] *= free
            tau[j] += free * feedforward[j]
    for k in range(width):
        j = index[BODY, k]
        if j < 0:
            break
        tau[j] += feedforward[j]


@inline
def _scheduled_legs(
    swing: int, gravity: NDArray[np.float64], generalized: NDArray[np.float64],
    kp: NDArray[np.float64], kd: NDArray[np.float64],
    tau: NDArray[np.float64], params: NDArray, index: NDArray[np.int64],
    servo_gains: NDArray[np.float64], weights: NDArray[np.float64],
    contact: NDArray[np.float64], share: NDArray[np.float64],
) -> None:  # fmt: skip
    """Step 7 on impedance drives: an unloaded ankle a soft impedance; each leg's hips and knee
    carry ``gravity`` less the foot's planned ``J^T f`` (its row of ``generalized``, nv), on
    gains scaled with its load; a waist carries gravity less both feet's."""
    p = params
    width = index.shape[1]
    for i in range(2):
        free = 1.0 - weights[i]
        for k in range(width):
            j = index[ANKLES + i, k]
            if j < 0:
                break
            kp[j] = free * p[P_SWING_ANKLE_STIFFNESS]
            kd[j] = free * servo_gains[2, j]
        for k in range(width):
            j = index[UPPER + i, k]
            if j < 0:
                break
            ff = gravity[j]
            if share[i] > 0.0:
                ff = ff - generalized[i, 6 + j]
            tau[j] += ff
        # the measured weight, not the latched one (unless latch_leg_stiffness)
        carried = weights[i] if p[P_LATCH_LEG_STIFFNESS] else contact[i]
        if p[P_SHARE_STIFFNESS] > 0:  # a leg the plan unloads gives way to the other
            carried *= _least(1.0, share[i] / p[P_SHARE_STIFFNESS])
        unloaded = 1.0 if swing == 1 - 2 * i else 1.0 - carried
        scale = 1.0 - unloaded * (1.0 - p[P_SWING_LEG_STIFFNESS])
        for k in range(width):
            j = index[UPPER + i, k]
            if j < 0:
                break
            kp[j] *= scale
            kd[j] *= scale
    for k in range(width):  # a waist between the base and the legs carries them too
        j = index[POSTURE, k]
        if j < 0:
            break
        ff = gravity[j]
        if share[0] > 0.0:
            ff -= generalized[0, 6 + j]
        if share[1] > 0.0:
            ff -= generalized[1, 6 + j]
        tau[j] += ff

"""The full body's per-tick log call, compiled: ``walker.walk_log``'s ``record_tick`` and
``fill_measured`` as one call (a lipm walk, which does not load numba, runs those two), with the
command's phase, heading, swing side, walking state and demand flag written too.

``record_packed`` works on the blocks the tick already has: the compiled controller's command
is views of one block (``walker.control.tick_kernels``' offsets, its first eight planar signals
in ``COMMAND_PLANAR`` order) and the MuJoCo robot's true state views of another
(``walker.interfaces.true_state_of``), so the call takes two arrays where ``record_tick`` takes
fifteen. It records the tick, then fills the next tick's measured rows from the same state (the
state after this tick's physics is the one the next tick measures): ``record_tick``'s copies and
``fill_measured``'s arithmetic, entry by entry on the blocks (no array views made in the kernel),
the same floats (the tests compare it with both, bit for bit). The call a tick makes,
``record_at``, takes the buffers, the state and the configuration as one table of their
addresses (``log_table``, ``walker.memory``): three arrays and scalars to unbox, not ten
arrays and five stores from Python.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker import walk_log
from walker.control import tick_kernels as tk
from walker.interfaces import (
    TRUE_STATE_SIZE,
    TS_COM,
    TS_COM_VELOCITY,
    TS_HEADING,
    TS_LEFT_FOOT,
    TS_LEFT_YAW,
    TS_RIGHT_FOOT,
    TS_RIGHT_YAW,
    TS_ZMP,
    TS_ZMP_OFFSET,
)
from walker.jit import inline, kernel
from walker.memory import address_of, bytes_at, floats_at, int64s_at

__all__ = ["TABLE", "log_table", "record_at", "record_packed"]


_C = (
    tk.ZMP_REFERENCE, tk.DEMAND, tk.DESIRED, tk.COM_REFERENCE, tk.DCM_REFERENCE,
    tk.COM_ESTIMATE, tk.DCM_ESTIMATE, tk.COM_DESIRED,
)  # fmt: skip
# the command block's first planar signals are COMMAND_PLANAR's, in its order, 2 floats each,
# and the measured ones fill_measured writes are MEASURED_PLANAR's, in its order
assert _C == tuple(range(0, 16, 2)) and walk_log.COMMAND_PLANAR[7] == "com_command"
_SLOT = walk_log.PLANAR_SLOT
_PREVIEW, _ZMP, _MEASURED = _SLOT["dcm_preview"], _SLOT["zmp_measured"], _SLOT["com_true"]
assert [_SLOT[k] - _MEASURED for k in walk_log.MEASURED_PLANAR] == list(range(5))
assert walk_log.MEASURED_PLANAR[:2] == ("com_true", "dcm_true")
assert walk_log.POSE_COLUMNS["left_foot"] == slice(0, 3)
assert walk_log.POSE_COLUMNS["right_foot"] == slice(3, 6)
assert [walk_log.POSE_COLUMNS[k] for k in ("left_foot_yaw", "right_foot_yaw", "heading")] == [
    6,
    7,
    8,
]


@inline
def record_packed(planar, poses, qpos_log, tick: int, command, dcm_preview, truth, qpos,
                  omega: float, noise) -> None:  # fmt: skip
    """``record_tick`` of tick ``tick`` from the command's block ``command`` (``tick_kernels``'
    offsets), its ``dcm_preview`` [m] (2,) and the packed true state after its physics
    ``truth`` (``true_state_of``), then ``fill_measured`` of tick ``tick + 1`` (if the buffers
    have it) from the same state, ``omega`` [1/s] and ``noise``.

    Args:
        planar, poses, qpos_log: the log's buffers (``walker.walk_log``), written.
        tick: the tick recorded.
        command: the compiled controller's block, (``tick_kernels.OUT_SIZE``,).
        dcm_preview: the command's ``dcm_preview`` [m] (2,).
        truth: the true state after the tick's physics, packed (``TRUE_STATE_SIZE``,).
        qpos: the configuration after it (empty: none logged).
        omega, noise: ``fill_measured``'s.
    """
    row = planar[tick]
    for i in range(2):  # record_tick: COMMAND_PLANAR order, then the ZMP measured
        for j in range(8):
            row[j, i] = command[2 * j + i]
        row[_PREVIEW, i] = dcm_preview[i]
        row[_ZMP, i] = truth[TS_ZMP + i]
    pose = poses[tick]
    for i in range(3):
        pose[i] = truth[TS_LEFT_FOOT + i]
        pose[3 + i] = truth[TS_RIGHT_FOOT + i]
    pose[6] = truth[TS_LEFT_YAW]
    pose[7] = truth[TS_RIGHT_YAW]
    pose[8] = truth[TS_HEADING]
    for i in range(qpos.size):
        qpos_log[tick, i] = qpos[i]
    nxt = tick + 1
    if nxt >= planar.shape[0]:
        return
    row = planar[nxt]
    for i in range(2):  # fill_measured's floats
        c = truth[TS_COM + i]
        d = c + truth[TS_COM_VELOCITY + i] / omega
        row[_MEASURED, i] = c
        row[_MEASURED + 1, i] = d
        row[_MEASURED + 2, i] = c + noise[nxt, 0, i]
        row[_MEASURED + 3, i] = d + noise[nxt, 1, i]
        row[_MEASURED + 4, i] = truth[TS_ZMP_OFFSET + i]


# ``record_at``'s table (``log_table``): the addresses of the log's buffers (``WalkLog``'s
# planar and poses, the configuration's, the noise, then ``TICK_ARRAYS``' first five: phase,
# heading reference, swing side, walking state, demand outside), of the packed true state and of
# the configuration logged, then the buffers' ticks and the configuration's size
(PLANAR, POSES, QPOS_LOG, NOISE, PHASE, HEADING_REFERENCE, SWING, STATE, OUTSIDE, TRUTH, QPOS,
 TICKS, QPOS_SIZE) = range(13)  # fmt: skip
TABLE = 13
_SLOTS = len(_SLOT)
assert walk_log.TICK_ARRAYS[:5] == (
    "phase", "heading_reference", "swing_side", "walking_state", "demand_outside_support"
)  # fmt: skip


def log_table(
    planar: NDArray[np.float64],
    poses: NDArray[np.float64],
    qpos_log: NDArray[np.float64],
    noise: NDArray[np.float64],
    phase: NDArray[np.int64],
    heading_reference: NDArray[np.float64],
    swing: NDArray[np.int64],
    state: NDArray[np.int64],
    outside: NDArray[np.bool_],
    truth: NDArray[np.float64],
    qpos: NDArray[np.float64],
) -> NDArray[np.int64]:
    """``record_at``'s table (``TABLE`` entries) of these arrays: the log's buffers (ticks
    rows each), the noise, the packed true state (``TRUE_STATE_SIZE`` floats or more) and the
    configuration logged (``qpos_log``'s columns). The caller keeps the arrays alive, unmoved,
    for as long as it passes the table.

    Raises:
        ValueError: an array is not laid out as ``record_at`` reads it.
    """
    n, nq = planar.shape[0], qpos_log.shape[1]
    arrays = (
        (planar, np.float64, (n, _SLOTS, 2)), (poses, np.float64, (n, 9)),
        (qpos_log, np.float64, (n, nq)), (noise, np.float64, (n, 2, 2)),
        (phase, np.int64, (n,)), (heading_reference, np.float64, (n,)),
        (swing, np.int64, (n,)), (state, np.int64, (n,)), (outside, np.bool_, (n,)),
        (truth, np.float64, truth.shape), (qpos, np.float64, (nq,)),
    )  # fmt: skip
    for at, (array, dtype, shape) in enumerate(arrays):
        if array.dtype != dtype or array.shape != shape or not array.flags.c_contiguous:
            raise ValueError(f"log_table: argument {at} is not {shape} {np.dtype(dtype)}")
    if truth.size < TRUE_STATE_SIZE:
        raise ValueError(f"log_table: the true state has fewer than {TRUE_STATE_SIZE} floats")
    out = np.zeros(TABLE, dtype=np.int64)
    out[:TICKS] = [address_of(array) for array, _, _ in arrays]
    out[TICKS], out[QPOS_SIZE] = n, nq
    return out


@kernel
def record_at(table, tick: int, command, dcm_preview, phase: int, heading_reference: float,
              swing: int, state: int, outside: bool, omega: float) -> None:  # fmt: skip
    """``record_packed`` on the arrays at ``table``'s addresses (``log_table``), and tick
    ``tick``'s phase, heading reference [rad], swing side, walking state and whether the
    demand is outside the support into their buffers.

    Args:
        table: ``log_table``'s.
        tick, command, dcm_preview, omega: ``record_packed``'s.
        phase, heading_reference, swing, state, outside: the command's ``phase``,
            ``heading``, ``swing_side``, ``walking_state`` and ``demand_outside_support``.
    """
    n, nq = table[TICKS], table[QPOS_SIZE]
    record_packed(
        floats_at(table[PLANAR], (n, _SLOTS, 2)), floats_at(table[POSES], (n, 9)),
        floats_at(table[QPOS_LOG], (n, nq)), tick, command, dcm_preview,
        floats_at(table[TRUTH], (TRUE_STATE_SIZE,)), floats_at(table[QPOS], (nq,)), omega,
        floats_at(table[NOISE], (n, 2, 2)),
    )  # fmt: skip
    int64s_at(table[PHASE], (n,))[tick] = phase
    floats_at(table[HEADING_REFERENCE], (n,))[tick] = heading_reference
    int64s_at(table[SWING], (n,))[tick] = swing
    int64s_at(table[STATE], (n,))[tick] = state
    bytes_at(table[OUTSIDE], (n,))[tick] = 1 if outside else 0

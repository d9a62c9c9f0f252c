"""The full body's per-tick log call, compiled: ``walker.walk_log``'s ``record_tick`` and
``fill_measured`` as one call (a lipm walk, which does not load numba, runs those two).

``record_packed`` works on the blocks the tick already has: the compiled controller's command
is views of one block (``walker.control.tick_kernels``' offsets, its first eight planar signals
in ``COMMAND_PLANAR`` order) and the MuJoCo robot's true state views of another
(``walker.interfaces.true_state_of``), so the call takes two arrays where ``record_tick`` takes
fifteen. It records the tick, then fills the next tick's measured rows from the same state (the
state after this tick's physics is the one the next tick measures): ``record_tick``'s copies and
``fill_measured``'s arithmetic, entry by entry on the blocks (no array views made in the kernel),
the same floats (the tests compare it with both, bit for bit).
"""

from __future__ import annotations

from walker import walk_log
from walker.control import tick_kernels as tk
from walker.interfaces import (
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
from walker.jit import kernel

__all__ = ["record_packed"]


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


@kernel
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

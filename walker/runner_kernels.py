"""Compiled kernels of the closed loop's per-tick logging (``walker.jit.kernel``).

``walker.walk_log.fill_measured`` compiled: the true and measured COM and DCM a tick logs and
hands the controller, one call instead of five NumPy operations on 2-vectors; and
``walker.walk_log.record_tick``: the tick's command and the state after its physics into the
log, one call instead of a concatenation and seven row writes. Only the full body's loop
imports this module (numba is loaded there anyway); a lipm walk runs the plain
``fill_measured`` and ``record_tick_numpy``.

The full body's loop runs both as one call a tick, ``record_packed``, on the blocks the tick
already has: the compiled controller's command is views of one block (``walker.control.
tick_kernels``' offsets, its first eight planar signals in ``COMMAND_PLANAR`` order) and
the MuJoCo robot's true state views of another (``walker.interfaces.true_state_of``), so the
call takes two arrays where ``record_tick`` takes fifteen. It records the tick, then fills the
next tick's measured rows from the same state (the state after this tick's physics is the one
the next tick measures): ``fill_measured`` and ``record_tick`` themselves, inlined, so the
floats are theirs.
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
from walker.jit import jit_enabled, kernel

__all__ = ["fill_measured", "record_packed", "record_tick"]

fill_measured = kernel(walk_log.fill_measured)
record_tick = kernel(walk_log.record_tick)


def _inline(fn):
    """``fn`` inlined into the kernel that calls it (compiled with it, in its cache entry);
    under WALKER_NO_JIT, the plain function."""
    if not jit_enabled():
        return fn
    import numba

    return numba.njit(inline="always")(fn)


_fill, _record = _inline(walk_log.fill_measured), _inline(walk_log.record_tick)
_C = (
    tk.ZMP_REFERENCE, tk.DEMAND, tk.DESIRED, tk.COM_REFERENCE, tk.DCM_REFERENCE,
    tk.COM_ESTIMATE, tk.DCM_ESTIMATE, tk.COM_DESIRED,
)  # fmt: skip
# the command block's first planar signals are COMMAND_PLANAR's, in its order, 2 floats each
assert _C == tuple(range(0, 16, 2)) and walk_log.COMMAND_PLANAR[7] == "com_command"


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
    _record(
        planar, poses, qpos_log, tick, command[0:2], command[2:4], command[4:6], command[6:8],
        command[8:10], command[10:12], command[12:14], command[14:16], dcm_preview,
        truth[TS_ZMP : TS_ZMP + 2], truth[TS_LEFT_FOOT : TS_LEFT_FOOT + 3],
        truth[TS_RIGHT_FOOT : TS_RIGHT_FOOT + 3], truth[TS_LEFT_YAW], truth[TS_RIGHT_YAW],
        truth[TS_HEADING], qpos,
    )  # fmt: skip
    if tick + 1 < planar.shape[0]:
        _fill(
            planar, tick + 1, truth[TS_COM : TS_COM + 2],
            truth[TS_COM_VELOCITY : TS_COM_VELOCITY + 2], truth[TS_ZMP_OFFSET : TS_ZMP_OFFSET + 2],
            omega, noise,
        )  # fmt: skip

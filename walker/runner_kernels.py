"""Compiled kernels of the closed loop's per-tick logging (``walker.jit.kernel``).

``walker.walk_log.fill_measured`` compiled: the true and measured COM and DCM a tick logs and
hands the controller, one call instead of five NumPy operations on 2-vectors; and
``walker.walk_log.record_tick``: the tick's command and the state after its physics into the
log, one call instead of a concatenation and seven row writes. Only the full body's loop
imports this module (numba is loaded there anyway); a lipm walk runs the plain
``fill_measured`` and ``record_tick_numpy``.
"""

from __future__ import annotations

from walker import walk_log
from walker.jit import kernel

__all__ = ["fill_measured", "record_tick"]

fill_measured = kernel(walk_log.fill_measured)
record_tick = kernel(walk_log.record_tick)

"""The phase schedule: when each phase of the walk starts under its present timing, and which
walking state (``walker.walking_state``) a tick is in.

Its explicit state is the ticks added to (or, after an early touch-down, taken from) each step's
single support, and the phase starts they imply.
"""

from __future__ import annotations

import sys
from bisect import bisect_right

import numpy as np
from numpy.typing import NDArray

from walker.walking_state import phase_state

__all__ = ["PhaseSchedule"]


class PhaseSchedule:
    """The phases' first ticks under step timing and touch-down cuts.

    Args:
        planner: the reference planner (``phase_starts``, ``settle_ticks``).
        footsteps: the walk's footsteps.
        land_row: ticks from a step's start to its nominal touch-down.
    """

    def __init__(self, planner, footsteps, land_row: int) -> None:
        self.planner = planner
        self.steps = footsteps.steps
        self.land_row = land_row
        self.extra_ticks = np.zeros(footsteps.steps, dtype=np.int64)
        self.set_starts(planner.phase_starts(footsteps))

    def set_starts(self, starts: NDArray[np.int64]) -> None:
        """The phases' first ticks, also as a list of ints (``bisect`` on it finds a tick's phase
        at a fraction of ``np.searchsorted``'s cost) and the run's tick count they imply."""
        self.starts = starts
        self.starts_list = [int(s) for s in starts]
        self.n_ticks = self.starts_list[-1] + self.planner.settle_ticks

    def retime(self, footsteps) -> None:
        """The phase starts again, after a change of ``extra_ticks``."""
        self.set_starts(self.planner.phase_starts(footsteps, self.extra_ticks))

    def phase(self, tick: int) -> int:
        """The phase ``tick`` is in (np.searchsorted(side="right") on the starts, less one)."""
        return bisect_right(self.starts_list, tick) - 1

    def land_tick(self, phase: int) -> int:
        """The touch-down tick of step ``phase`` under the present timing (re-timed or cut)."""
        return self.starts_list[phase] + self.land_row + int(self.extra_ticks[phase - 1])

    def double_support_from(self, phase: int) -> int:
        """The first tick of ``phase`` whose ``state`` without a swing is double support (the
        later ones are too; the earlier ones are standing): the phase's start in a step, the
        initial stand's weight shift, never (``sys.maxsize``) in the final stand."""
        if 1 <= phase <= self.steps:
            return -sys.maxsize
        if phase == 0:
            return self.starts_list[0] + self.land_row
        return sys.maxsize

    def state(self, tick: int, phase: int, swing_side: int) -> int:
        """The walking state of ``tick`` in ``phase`` with the plan's ``swing_side`` there."""
        return phase_state(
            phase, swing_side, tick - self.starts_list[phase], self.land_row, self.steps
        )

"""Touch-down detection: a swing foot that carries load before its planned touch-down.

Its explicit state is the thresholds (load, window, on-time margin) and the touch-downs it has
detected.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["TouchdownDetector"]


class TouchdownDetector:
    """Ends a single support early when the swing foot carries ``load`` [N] in the last
    ``window_ticks`` of its swing but before its last ``on_time_ticks``: it has landed early (the
    swing target is within millimetres of the floor for its last tens of milliseconds, and a
    pushed body brings it down), and a load the plan does not give it is a ZMP on a foot the LQG
    does not count on. A load of 0 detects nothing.

    On time: fast steps land 10-25 ms early on every step, unpushed, with half the weight and
    more (SD 0.6 s, SL 0.27 m, 0.23 s of double support), where the swing target is 0.5-1.5 mm
    above the floor; cut, every step of such a walk would start earlier than planned and the
    sagittal DCM would fall behind its reference."""

    def __init__(self, load: float, window_ticks: int, on_time_ticks: int, dt: float) -> None:
        self.load = load
        self.window_ticks = window_ticks
        self.on_time_ticks = on_time_ticks
        self.dt = dt
        self.touchdowns: list[tuple[float, int, float]] = []  # (time, step, how early [s])

    @property
    def enabled(self) -> bool:
        return self.load > 0.0

    def in_window(self, early: int) -> bool:
        """Whether a swing due down in ``early`` ticks is in its last ``window_ticks`` but not in
        its last ``on_time_ticks``: the ticks in which ``detect`` looks for a landing."""
        return self.on_time_ticks < early <= self.window_ticks

    def window(self, land: int) -> tuple[int, int]:
        """The ticks [lo, hi) that are ``in_window`` for a swing due down at tick ``land``."""
        return land - self.window_ticks, land - self.on_time_ticks

    def detect(
        self, tick: int, phase: int, early: int, swing_side: int, foot_force: NDArray[np.float64]
    ) -> bool:
        """Whether step ``phase``'s swing foot (``swing_side``, +1 left), due down in ``early``
        ticks, has landed at ``tick`` under the feet's vertical forces ``foot_force`` (left,
        right) [N]; a detection is recorded in ``touchdowns``."""
        if not self.in_window(early):
            # not in the swing's last window (or in the double support), or on time: in its last
            # touchdown_on_time the swing target is within about a millimetre of the floor
            return False
        if float(foot_force[0 if swing_side == 1 else 1]) < self.load:
            return False
        self.touchdowns.append((tick * self.dt, phase, early * self.dt))
        return True

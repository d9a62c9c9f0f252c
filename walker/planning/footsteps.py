"""Footstep planner: where each foot lands, from SL, SW, SD and a step count.

The walk is a sequence of phases of one step duration each:

- phase 0: standing on both feet, ZMP at the midpoint between them (the robot starts still);
- phases 1..N: step k, single support on one foot while the other swings to ``landings[k-1]``;
- phase N+1: standing on both feet again, ZMP at their midpoint (the robot ends still).

The last step brings the swing foot beside the stance foot, so the walk ends with the feet side by
side. The support points ``supports[k]`` (the ZMP of phase k) are derived from the landings, so
moving a landing (online step adjustment) moves every support that depends on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["FootstepPlan", "plan_footsteps", "LEFT", "RIGHT"]

LEFT = 1
RIGHT = -1


@dataclass
class FootstepPlan:
    """Footsteps of a walk in the world frame (x forward, y left), feet never rotate.

    Attributes:
        initial_left: left foot centre before the walk [m], shape (2,).
        initial_right: right foot centre before the walk [m], shape (2,).
        landings: landing point of the swing foot of step k in row k-1 [m], shape (N, 2).
        swing_side: which foot swings in step k (LEFT or RIGHT) in entry k-1, shape (N,).
    """

    initial_left: NDArray[np.float64]
    initial_right: NDArray[np.float64]
    landings: NDArray[np.float64]
    swing_side: NDArray[np.int64]

    @property
    def steps(self) -> int:
        return int(self.landings.shape[0])

    @property
    def phases(self) -> int:
        """Number of phases: initial stand, N steps, final stand."""
        return self.steps + 2

    def copy(self) -> FootstepPlan:
        return FootstepPlan(
            self.initial_left.copy(),
            self.initial_right.copy(),
            self.landings.copy(),
            self.swing_side.copy(),
        )

    def foot_at_phase_start(self, phase: int, side: int) -> NDArray[np.float64]:
        """Position of foot ``side`` at the start of ``phase``, before that phase's swing [m].

        Steps alternate feet, so the last step of ``side`` before ``phase`` is one of the two
        previous steps: O(1) however long the walk.
        """
        for k in (phase - 1, phase - 2):
            if 1 <= k <= self.steps and self.swing_side[k - 1] == side:
                return self.landings[k - 1]
        return self.initial_left if side == LEFT else self.initial_right

    def support(self, phase: int) -> NDArray[np.float64]:
        """ZMP support point of ``phase`` [m]: the feet midpoint when standing, else the stance foot."""
        if 1 <= phase <= self.steps:
            return self.foot_at_phase_start(phase, -int(self.swing_side[phase - 1]))
        phase = min(phase, self.steps + 1)
        return 0.5 * (
            self.foot_at_phase_start(phase, LEFT) + self.foot_at_phase_start(phase, RIGHT)
        )

    def supports(self) -> NDArray[np.float64]:
        """ZMP support point of every phase [m], shape (N+2, 2)."""
        return np.array([self.support(k) for k in range(self.phases)])

    def shift_from(self, step: int, offset: NDArray[np.float64]) -> None:
        """Move the landing of ``step`` (1-based) and of every later step by ``offset`` [m]."""
        self.landings[step - 1 :] += offset


def plan_footsteps(
    steps: int,
    step_length: float,
    step_lateral: float,
    step_width: float,
    first_swing: str = "auto",
) -> FootstepPlan:
    """Plan ``steps`` steps along the step vector (step_length, step_lateral) per step.

    Args:
        steps: number of swing steps N (>= 1); the last one closes the feet side by side.
        step_length: forward (x) advance of the walking path per step [m]; negative walks backward.
        step_lateral: sideways (y) advance per step [m]; with step_length gives a diagonal walk.
        step_width: lateral distance between the foot centres [m].
        first_swing: "left", "right", or "auto" (the foot on the side the walk heads to, else left).

    Returns:
        The footstep plan. Step j (1..N-1) lands at j * (step_length, step_lateral) offset by half the
        step width to its side; step N lands beside the stance foot.
    """
    if first_swing == "auto":
        first_swing = "right" if step_lateral < 0 else "left"
    side = LEFT if first_swing == "left" else RIGHT
    half = np.array([0.0, 0.5 * step_width])
    initial_left = half.copy()
    initial_right = -half
    advance = np.array([step_length, step_lateral])
    landings = np.empty((steps, 2))
    sides = np.empty(steps, dtype=np.int64)
    for j in range(1, steps + 1):
        sides[j - 1] = side
        path = advance * (j if j < steps else j - 1)
        landings[j - 1] = path + side * half
        side = -side
    return FootstepPlan(initial_left, initial_right, landings, sides)

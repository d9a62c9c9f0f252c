"""Footstep planner: where each foot lands and which way it points, from SL, SW, SD, the turn
per step and a step count, or from an explicit list.

The walk is a sequence of phases of one step duration each:

- phase 0: standing on both feet, ZMP at the midpoint between them (the robot starts still);
- phases 1..N: step k, single support on one foot while the other swings to ``landings[k-1]``;
- phase N+1: standing on both feet again, ZMP at their midpoint (the robot ends still).

The last generated step brings the swing foot beside the stance foot, so the walk ends with the
feet side by side. The support points ``supports[k]`` (the ZMP of phase k) are derived from the
landings, so moving a landing (online step adjustment) moves every support that depends on it.

Headings. Every landing has a yaw (heading of the sole's x axis, counter-clockwise from world x
[rad]); the feet start at yaw 0. Positions, the ZMP, COM and DCM stay in the world frame: a turn
only rotates the soles, hence the support polygons. A turning gait walks an arc: the path frame
advances by the step vector along its mid-step heading and turns ``turn`` per step, so its origin
stays on a circle of radius ``|step vector| / (2 sin(turn / 2))``.

The module also holds the plan's geometry checks (the soles as rotated rectangles, their
clearance and the sweep of a swing between lift-off and touch-down), which the scenario uses to
refuse feet that would collide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FootstepPlan",
    "plan_footsteps",
    "footsteps_from_list",
    "LEFT",
    "RIGHT",
    "rotation_2d",
    "sole_corners",
    "sole_clearance",
    "swing_clearance",
    "wrap_angle",
    "SWEEP_SAMPLES",
]

LEFT = 1
RIGHT = -1
# Poses of a swing between lift-off and touch-down at which its clearance is checked: the
# sole centre moves on a straight line and its yaw with the same smooth profile (swing.py)
SWEEP_SAMPLES = 21


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rotation_2d(yaw: float) -> NDArray[np.float64]:
    """The 2x2 rotation by ``yaw`` [rad] (counter-clockwise)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def sole_corners(
    centre: NDArray[np.float64], yaw: float, length: float, width: float
) -> NDArray[np.float64]:
    """Corners of a sole of ``length`` x ``width`` [m] centred at ``centre`` and turned by ``yaw``
    [rad], counter-clockwise from the front-left one, shape (4, 2)."""
    hx, hy = 0.5 * length, 0.5 * width
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(centre, dtype=float) + local @ rotation_2d(yaw).T


def sole_clearance(
    stance: NDArray[np.float64],
    stance_yaw: float,
    other: NDArray[np.float64],
    other_yaw: float,
    length: float,
    width: float,
) -> float:
    """How far apart two soles are [m], in the stance sole's frame: positive when they are
    apart, zero when they touch, negative when they overlap.

    The separating-axis measure of two convex polygons: the largest gap between their
    projections on any edge normal of either. It is the distance between the soles when the
    closest features are an edge and a corner (two soles side by side: their lateral gap), a
    lower bound of it otherwise, and it is negative exactly when they overlap (then minus the
    smallest push along those axes that would part them).
    """
    rotation = rotation_2d(-stance_yaw)
    a = sole_corners(np.zeros(2), 0.0, length, width)
    b = (sole_corners(other, other_yaw, length, width) - stance) @ rotation.T
    relative = other_yaw - stance_yaw
    axes = np.array(
        [[1.0, 0.0], [0.0, 1.0], [math.cos(relative), math.sin(relative)],
         [-math.sin(relative), math.cos(relative)]]
    )  # fmt: skip
    gaps = []
    for n in axes:
        pa, pb = a @ n, b @ n
        gaps.append(max(pb.min() - pa.max(), pa.min() - pb.max()))
    return float(max(gaps))


def swing_clearance(
    stance: NDArray[np.float64],
    stance_yaw: float,
    lift_off: NDArray[np.float64],
    lift_off_yaw: float,
    landing: NDArray[np.float64],
    landing_yaw: float,
    length: float,
    width: float,
    samples: int = SWEEP_SAMPLES,
) -> tuple[float, float]:
    """The smallest clearance [m] of a swing sole from the stance sole, and where it is (0 at
    lift-off, 1 at touch-down): the swing sole's centre moves on the straight line from
    ``lift_off`` to ``landing`` while its yaw moves in proportion, as the swing spline does.

    Checked at ``samples`` evenly spaced poses, both ends included; the swing's height is
    ignored (near lift-off and touch-down the foot is at the floor).
    """
    lift_off, landing = np.asarray(lift_off, float), np.asarray(landing, float)
    best, where = math.inf, 0.0
    for u in np.linspace(0.0, 1.0, samples):
        centre = lift_off + u * (landing - lift_off)
        yaw = lift_off_yaw + u * (landing_yaw - lift_off_yaw)
        gap = sole_clearance(stance, stance_yaw, centre, yaw, length, width)
        if gap < best:
            best, where = gap, float(u)
    return best, where


@dataclass
class FootstepPlan:
    """Footsteps of a walk in the world frame (x forward, y left, yaw counter-clockwise).

    Attributes:
        initial_left: left foot centre before the walk [m], shape (2,).
        initial_right: right foot centre before the walk [m], shape (2,).
        landings: landing point of the swing foot of step k in row k-1 [m], shape (N, 2).
        swing_side: which foot swings in step k (LEFT or RIGHT) in entry k-1, shape (N,).
        landing_yaws: heading of the swing foot at landing k in entry k-1 [rad], shape (N,);
            unwrapped, so consecutive headings differ by the turn actually made. Zero (the feet
            never rotate) when not given.
        initial_left_yaw: heading of the left foot before the walk [rad].
        initial_right_yaw: heading of the right foot before the walk [rad].
    """

    initial_left: NDArray[np.float64]
    initial_right: NDArray[np.float64]
    landings: NDArray[np.float64]
    swing_side: NDArray[np.int64]
    landing_yaws: NDArray[np.float64] = field(default=None)  # type: ignore[assignment]
    initial_left_yaw: float = 0.0
    initial_right_yaw: float = 0.0

    def __post_init__(self) -> None:
        if self.landing_yaws is None:
            self.landing_yaws = np.zeros(self.landings.shape[0])

    @property
    def steps(self) -> int:
        return int(self.landings.shape[0])

    @property
    def phases(self) -> int:
        """Number of phases: initial stand, N steps, final stand."""
        return self.steps + 2

    @property
    def turns(self) -> bool:
        """Whether any foot ever points elsewhere than +x."""
        return bool(
            np.any(self.landing_yaws != 0.0)
            or self.initial_left_yaw != 0.0
            or self.initial_right_yaw != 0.0
        )

    def copy(self) -> FootstepPlan:
        return FootstepPlan(
            self.initial_left.copy(),
            self.initial_right.copy(),
            self.landings.copy(),
            self.swing_side.copy(),
            self.landing_yaws.copy(),
            self.initial_left_yaw,
            self.initial_right_yaw,
        )

    def _last_step_of(self, phase: int, side: int) -> int:
        """The last step (1-based) of foot ``side`` before ``phase``, or 0 if none.

        Steps alternate feet, so it is one of the two previous steps: O(1) however long the walk.
        """
        steps, sides = self.landings.shape[0], self.swing_side
        for k in (phase - 1, phase - 2):
            if 1 <= k <= steps and sides.item(k - 1) == side:
                return k
        return 0

    def foot_at_phase_start(self, phase: int, side: int) -> NDArray[np.float64]:
        """Position of foot ``side`` at the start of ``phase``, before that phase's swing [m]."""
        k = self._last_step_of(phase, side)
        if k:
            return self.landings[k - 1]
        return self.initial_left if side == LEFT else self.initial_right

    def yaw_at_phase_start(self, phase: int, side: int) -> float:
        """Heading of foot ``side`` at the start of ``phase``, before that phase's swing [rad]."""
        k = self._last_step_of(phase, side)
        if k:
            return float(self.landing_yaws[k - 1])
        return self.initial_left_yaw if side == LEFT else self.initial_right_yaw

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

    def final_heading(self) -> float:
        """The heading the walk ends with: the mean of the two feet's last headings [rad]."""
        end = self.steps + 1
        return 0.5 * (self.yaw_at_phase_start(end, LEFT) + self.yaw_at_phase_start(end, RIGHT))

    def shift_from(self, step: int, offset: NDArray[np.float64]) -> None:
        """Move the landing of ``step`` (1-based) and of every later step by ``offset`` [m]."""
        self.landings[step - 1 :] += offset


def _first_side(first_swing: str, toward_left: bool) -> int:
    if first_swing == "auto":
        first_swing = "left" if toward_left else "right"
    return LEFT if first_swing == "left" else RIGHT


def plan_footsteps(
    steps: int,
    step_length: float,
    step_lateral: float,
    step_width: float,
    first_swing: str = "auto",
    turn: float = 0.0,
) -> FootstepPlan:
    """Plan ``steps`` steps along the step vector (step_length, step_lateral) per step.

    Args:
        steps: number of swing steps N (>= 1); the last one closes the feet side by side.
        step_length: forward (x) advance of the walking path per step [m]; negative walks backward.
        step_lateral: sideways (y) advance per step [m]; with step_length gives a diagonal walk.
        step_width: lateral distance between the foot centres [m].
        first_swing: "left", "right", or "auto" (the foot on the side the walk heads to, else
            left; on a turning gait, the foot on the side it turns to).
        turn: heading change of the path per step [rad], counter-clockwise positive.

    Returns:
        The footstep plan. Step j (1..N-1) lands at the path frame j offset by half the step
        width to its side, with the frame's heading; step N lands beside the stance foot. The
        path frame j is the origin turned by j * turn; without a turn its origin is
        j * (step_length, step_lateral), with one it is the sum of the step vectors each turned
        by its mid-step heading (i + 1/2) * turn, i = 0..j-1, which is
        ``sin(j turn / 2) / sin(turn / 2)`` times the step vector turned by ``j turn / 2``.
    """
    toward_left = (turn > 0) if turn != 0 else not (step_lateral < 0)
    side = _first_side(first_swing, toward_left)
    half = np.array([0.0, 0.5 * step_width])
    initial_left = half.copy()
    initial_right = -half
    advance = np.array([step_length, step_lateral])
    landings = np.empty((steps, 2))
    yaws = np.zeros(steps)
    sides = np.empty(steps, dtype=np.int64)
    for j in range(1, steps + 1):
        sides[j - 1] = side
        frame = j if j < steps else j - 1
        if turn == 0:  # the straight walk: exact multiples of the advance, no trigonometry
            path = advance * frame
            landings[j - 1] = path + side * half
        else:
            heading = frame * turn
            chord = math.sin(0.5 * frame * turn) / math.sin(0.5 * turn)
            path = chord * (rotation_2d(0.5 * frame * turn) @ advance)
            landings[j - 1] = path + rotation_2d(heading) @ (side * half)
            yaws[j - 1] = heading
        side = -side
    return FootstepPlan(initial_left, initial_right, landings, sides, yaws)


def footsteps_from_list(
    positions: NDArray[np.float64],
    yaws: NDArray[np.float64],
    step_width: float,
    first_swing: str = "auto",
) -> FootstepPlan:
    """A plan from explicit landings: sole centres [m] (N, 2) and headings [rad] (N,) in order.

    The feet start side by side ``step_width`` apart at the origin, facing +x; they alternate,
    the first to swing given by ``first_swing`` ("auto": the side of the first landing, left
    when it is on the centre line). Each heading is unwrapped against the heading of the foot
    it is placed beside, so a list may give 350 then 10 degrees for a 20 degree turn.
    """
    positions = np.array(positions, dtype=float).reshape(-1, 2)
    n = positions.shape[0]
    side = _first_side(first_swing, not (n and positions[0, 1] < 0))
    sides = np.empty(n, dtype=np.int64)
    unwrapped = np.empty(n)
    previous = 0.0  # the heading of the foot the next one lands beside
    for k in range(n):
        sides[k] = side
        unwrapped[k] = previous + wrap_angle(float(yaws[k]) - previous)
        previous = unwrapped[k]
        side = -side
    half = np.array([0.0, 0.5 * step_width])
    return FootstepPlan(half.copy(), -half, positions, sides, unwrapped)

"""The LIPM bound on a short push: the largest DCM jump the support polygon (and one step) absorbs.

In the LIPM the DCM error e obeys de/dt = omega (e - dp), with dp the ZMP offset from its
reference, confined to the support polygon. A short push of F newtons for ``duration`` seconds
changes the COM velocity by F duration / m and the DCM by that over omega. With fixed footsteps
the largest DCM jump that can still be caught is the distance from the reference ZMP to the edge
of the support polygon along the push direction (half the foot length forwards, half the foot
width sideways in single support), so ``bound_force_n = m omega jump / duration``. One adjusted
step of reach r (``step_adjustment.max_offset``, a box in x and y) landing at the planned time,
``time_left`` after the push, adds ``r exp(-omega time_left)`` to the catchable jump (obliquely:
the polygon grown by the reach box scaled by that factor). With step timing adaptation
(``step_adjustment.timing``) the step may land earlier than planned, which shrinks
exp(omega time_left): the one-step bound is the one of a step at the planned time, and a timing
run can exceed it. omega here is the real robot's, from
``robot.com_height`` (the physics), not the controller's assumed height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from walker.control import SupportPolygon, foot_corners
from walker.control.lipm import omega_for_height
from walker.planning.footsteps import rotation_2d
from walker.scenario import Scenario

__all__ = ["PushBound", "push_bound"]


@dataclass(frozen=True)
class PushBound:
    """The LIPM limit for a short push in one direction at one time.

    Attributes:
        omega: the real robot's natural frequency sqrt(g / robot.com_height) [1/s].
        dcm_jump_m: the largest DCM jump fixed footsteps can absorb [m].
        force_n: the push force that makes that jump over the push duration [N].
        step_reach_m: reach of one adjusted step along the direction (0 if none is left) [m].
        time_left_s: time from the push to the landing of that step [s] (None if none).
        dcm_jump_with_step_m: the edge of the support polygon grown by the reach box times
            exp(-omega time_left) (along x or y: dcm_jump_m + step_reach_m exp(-omega time_left)) [m].
        force_with_step_n: the force for that jump [N].
    """

    omega: float
    dcm_jump_m: float
    force_n: float
    step_reach_m: float
    time_left_s: float | None
    dcm_jump_with_step_m: float
    force_with_step_n: float


def _ray_to_edge(polygon: SupportPolygon, origin: NDArray, u: NDArray) -> float:
    """Distance from ``origin`` (inside) along unit ``u`` to the polygon's boundary [m]."""
    along = polygon.normals @ u
    room = polygon.offsets - polygon.normals @ origin
    hits = room[along > 1e-12] / along[along > 1e-12]
    return float(max(0.0, hits.min())) if hits.size else math.inf


def _box_reach(half: NDArray, u: NDArray) -> float:
    """Distance from the centre of an axis-aligned box of half-sides ``half`` to its edge along u."""
    along = np.abs(u)
    return min(
        (float(h / a) for h, a in zip(half, along, strict=True) if a > 1e-12), default=math.inf
    )


def push_bound(scenario: Scenario, direction_deg: float, time: float, duration: float) -> PushBound:
    """The LIPM bound for a ``duration``-second push in ``direction_deg`` starting at ``time``.

    Fixed footsteps: the support polygon at ``time`` (stance foot in single support, both feet when
    standing or in double support), measured from the planned ZMP (its centre) along the push.
    With one step: the next landing that step adjustment may still move (not within
    ``step_adjustment.lock_time`` of touch-down), its reach being the ``max_offset`` box along the
    push direction. This ignores the inward limit (``min_foot_separation``), so it is optimistic
    for pushes towards the stance foot.
    """
    g, r, sa = scenario.gait, scenario.robot, scenario.step_adjustment
    omega = omega_for_height(r.com_height)
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    steps = scenario.footstep_plan()
    sd, ssd = g.step_duration, g.single_support_duration
    phase = min(int(math.floor(time / sd + 1e-9)), steps.steps + 1)
    in_single = 1 <= phase <= steps.steps and time - phase * sd < ssd - 1e-9
    if in_single:
        stance = steps.support(phase)
        stance_yaw = steps.yaw_at_phase_start(phase, -int(steps.swing_side[phase - 1]))
        corners = foot_corners(stance, r.foot_length, r.foot_width, stance_yaw)
        origin = stance
    else:  # standing or double support: both feet, ZMP reference between them (midpoint)
        side_phase = min(phase + 1, steps.phases - 1) if 1 <= phase <= steps.steps else phase
        left = steps.foot_at_phase_start(side_phase, 1)
        right = steps.foot_at_phase_start(side_phase, -1)
        left_yaw = steps.yaw_at_phase_start(side_phase, 1)
        right_yaw = steps.yaw_at_phase_start(side_phase, -1)
        corners = np.vstack(
            [
                foot_corners(left, r.foot_length, r.foot_width, left_yaw),
                foot_corners(right, r.foot_length, r.foot_width, right_yaw),
            ]
        )
        origin = 0.5 * (left + right)
    jump = _ray_to_edge(SupportPolygon.from_points(corners), origin, u)
    # The next landing that can still be adjusted.
    # Computed whether or not the scenario enables step adjustment: what one step could add.
    reach, time_left = 0.0, None
    for k in range(max(phase, 1), steps.steps + 1):
        left_s = k * sd + ssd - time
        if left_s > sa.lock_time + 1e-9:
            # the reach box is the stance foot's (step adjustment works in its frame)
            yaw = steps.yaw_at_phase_start(k, -int(steps.swing_side[k - 1]))
            u_stance = u if yaw == 0.0 else rotation_2d(-yaw) @ u
            reach, time_left, stance_yaw = (
                _box_reach(np.asarray(sa.max_offset), u_stance),
                left_s,
                yaw,
            )
            break
    jump_step = jump
    if time_left is not None:
        # The catchable DCM errors: the support polygon grown by the step's reach box scaled by
        # exp(-omega time_left) (a Minkowski sum); for a push along x or y that is just
        # jump + reach exp(-omega time_left), obliquely it is a little more.
        hx, hy = np.asarray(sa.max_offset) * math.exp(-omega * time_left)
        box = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        if stance_yaw != 0.0:
            box = box @ rotation_2d(stance_yaw).T
        grown = (corners[:, None, :] + box[None, :, :]).reshape(-1, 2)
        jump_step = _ray_to_edge(SupportPolygon.from_points(grown), origin, u)
    scale = r.mass * omega / duration  # F = m omega jump / duration
    return PushBound(omega, jump, scale * jump, reach, time_left, jump_step, scale * jump_step)

"""Whether the robot can walk a scenario's gait: the geometry checks the loader makes.

``walker.scenario`` checks each field on its own (types, ranges, whole multiples of the control
period); the checks here need the robot model and a plan of the walk: the feet apart and clear of
each other at touch-down and along the swing, every double-support stance and swing within the
legs' reach, each step's heading change within the hips' yaw range, a timing reach box the legs
reach, and the landing speed the controller can re-plan at. Each raises ``ScenarioError`` naming
the field to change and what is allowed.

The scenario loader calls these (``walker.scenario``, lazily); this module never imports the
schema at run time: it reads a scenario's values and asks it for its footstep plan
(``Scenario.footstep_plan``), and makes the walk's reference plan with the controller's planner
(``walker.control.controller.reference_planner``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from walker.control.constants import REPLAN_TOLERANCE_M
from walker.control.controller import reference_planner
from walker.errors import ScenarioError
from walker.planning.footsteps import LEFT, sole_clearance, swing_clearance
from walker.robot_model import MIN_KNEE_BEND, LegGeometry, RobotModel

if TYPE_CHECKING:
    from walker.planning.reference import Plan
    from walker.scenario import Gait, Scenario, StepAdjustment

__all__ = [
    "GEOMETRY_TOLERANCE",
    "check_adjustment_reach",
    "check_foot_gap",
    "check_landing_speed",
    "check_steps",
    "hip_yaw_limit",
    "leg_geometry",
    "worst_leg_extension",
]

GEOMETRY_TOLERANCE = 1e-9  # [m] float rounding allowed in the foot-gap and reach checks


def check_landing_speed(max_landing_speed: float, control_dt: float, where: str) -> None:
    """Refuse a landing speed limit that moves the landing less per control tick than the
    controller's re-planning threshold (``REPLAN_TOLERANCE_M``): it would never re-plan."""
    if max_landing_speed * control_dt < REPLAN_TOLERANCE_M - 1e-12:
        raise ScenarioError(
            where,
            "step_adjustment.max_landing_speed",
            f"must move the landing at least {REPLAN_TOLERANCE_M * 1e3:g} mm per control tick "
            f"(the smallest change that re-plans): at least "
            f"{REPLAN_TOLERANCE_M / control_dt:g} m/s with controller.control_dt = "
            f"{control_dt:g} s, got {max_landing_speed:g}",
        )


def check_steps(s: Scenario, robot: RobotModel, where: str) -> None:
    """Refuse steps the robot cannot take: feet that collide or cross, stances, swings and turns
    beyond the legs' reach or the hips' yaw range (an explicit footstep list step by step, a
    generated gait by its worst stances), then the walk's reference plan beyond the legs' reach
    where the support changes and along the swing."""
    g = s.gait
    check_foot_gap(g, s.robot.foot_width, where)  # the initial stance: step_width apart
    if s.footsteps:
        _check_footstep_list(s, robot, where)
    else:
        _check_reach(g, robot, where)
        if g.turn != 0:
            _check_turn(s, robot, where)
    _check_planned_reach(s, robot, where)


def leg_geometry(robot: RobotModel, side: str) -> LegGeometry:
    """The ``side`` ("left" or "right") leg of a robot, as the gait checks measure it."""
    return robot.foot(side).leg


def _double_support_stances(g: Gait) -> tuple[tuple[float, float], ...]:
    """(fore-aft, lateral) distance between the sole centres in each double support [m].

    From ``plan_footsteps``: every landing (the first one from the initial stance included) is
    (step_length, step_lateral +- step_width) from the stance foot, the sign alternating with the
    swing side; the walk starts and ends (the closing step) with the feet side by side,
    step_width apart.
    """
    forward, lateral, width = abs(g.step_length), abs(g.step_lateral), g.step_width
    return ((forward, width + lateral), (forward, abs(width - lateral)), (0.0, width))


def worst_leg_extension(g: Gait, leg: LegGeometry) -> float:
    """The longest hip-to-ankle distance of ``leg`` over the double supports of the gait [m].

    For the bundled biped at the corner of its gait envelope (step_length 0.3 m, step_lateral 0.1 m,
    step_width 0.2 m): soles 0.3 m apart fore-aft and 0.3 m sideways, so dx = 0.15 m,
    dy = 0.15 - 0.05 = 0.10 m, dz = 0.9198 - 0.06 = 0.8598 m and the leg stretches to 0.8785 m,
    inside the 0.8930 m it reaches with the knee bent MIN_KNEE_BEND (0.25 rad).
    """
    return max(leg.extension(forward, lateral) for forward, lateral in _double_support_stances(g))


def check_foot_gap(g: Gait, foot_width: float, where: str) -> None:
    """Refuse feet that collide: consecutive stances are step_width +- step_lateral apart."""
    gap = g.step_width - abs(g.step_lateral)  # the closest the two sole centres come sideways
    if gap >= foot_width - GEOMETRY_TOLERANCE:
        return
    if g.step_lateral == 0:
        raise ScenarioError(
            where,
            "gait.step_width",
            f"must be at least robot.foot_width ({foot_width:g} m) or the feet overlap",
        )
    raise ScenarioError(
        where,
        "gait.step_lateral",
        f"feet would collide: step_width - |step_lateral| = {gap:.3f} m is less than "
        f"robot.foot_width {foot_width:.3f} m; allowed: |step_lateral| <= step_width - "
        f"robot.foot_width = {max(g.step_width - foot_width, 0.0):.3f} m",
    )


def _robot_file(robot: RobotModel) -> str:
    """The robot's file name, as the messages name it (the robot file, not its scene)."""
    return Path(robot.pinocchio_path).name


def _leg_facts(leg: LegGeometry, side: str, robot: RobotModel) -> str:
    offset = f" + {leg.knee_offset:g} m along the knee" if leg.knee_offset else ""
    return (
        f"more than the {leg.reach:.3f} m the {side} leg of {_robot_file(robot)} reaches (thigh "
        f"{leg.thigh:g} m + shank {leg.shank:g} m{offset}, knee bent at least {MIN_KNEE_BEND:g} "
        f"rad, hip {leg.hip_height:.3f} m above the floor)"
    )


def check_adjustment_reach(sa: StepAdjustment, robot: RobotModel, where: str) -> None:
    """Refuse a timing reach box the legs cannot reach at its far corners (a landing as far
    ahead or behind and as far out as it allows), or narrower than the feet's separation."""
    back, forward, out = sa.reach
    if out < sa.min_foot_separation:
        raise ScenarioError(
            where,
            "step_adjustment.reach",
            f"its out-reach ({out:g} m, the third entry) must be at least "
            f"step_adjustment.min_foot_separation ({sa.min_foot_separation:g} m)",
        )
    for side in ("left", "right"):
        leg = leg_geometry(robot, side)
        far = max(leg.extension(forward, out), leg.extension(back, out))
        if far > leg.reach + GEOMETRY_TOLERANCE:
            raise ScenarioError(
                where,
                "step_adjustment.reach",
                f"[{back:g}, {forward:g}, {out:g}] m reaches beyond the leg: a landing "
                f"{max(forward, back):g} m ahead or behind and {out:g} m out of the stance foot "
                f"puts the ankle {far:.3f} m from the hip, {_leg_facts(leg, side, robot)}; "
                f"allowed: a reach whose far corners the leg reaches",
            )


def _check_reach(g: Gait, robot: RobotModel, where: str) -> None:
    """Refuse a gait whose double-support stance the legs of the model cannot reach."""
    for side in ("left", "right"):
        leg = leg_geometry(robot, side)
        reach = leg.reach
        extension = worst_leg_extension(g, leg)
        if extension <= reach + GEOMETRY_TOLERANCE:
            continue
        facts = _leg_facts(leg, side, robot)
        stand = leg.extension(0.0, g.step_width)
        if stand > reach + GEOMETRY_TOLERANCE:  # standing still already out of reach
            raise ScenarioError(
                where,
                "gait.step_width",
                f"feet too far apart: standing step_width apart the hip-to-ankle distance is "
                f"{stand:.3f} m, {facts}",
            )
        # the fore-aft room left by the worst sideways offset of a stepping stance
        lateral = max(
            abs(0.5 * sep + leg.ankle_outward - leg.hip_lateral)
            for _, sep in _double_support_stances(g)[:2]
        )
        room = reach**2 - (leg.hip_height - leg.ankle_height) ** 2 - lateral**2
        longest = 2.0 * (math.sqrt(max(room, 0.0)) - abs(leg.ankle_forward - leg.hip_forward))
        allowed = (
            f"|step_length| <= {longest:.3f} m at this step_width and step_lateral"
            if longest > 0
            else "a smaller |step_lateral|"
        )
        raise ScenarioError(
            where,
            "gait.step_length",
            f"step beyond the leg's reach: in double support the hip-to-ankle distance would be "
            f"{extension:.3f} m, {facts}; allowed: {allowed}",
        )


def hip_yaw_limit(robot: RobotModel) -> float | None:
    """How far each hip can turn its leg about the vertical [rad] (``RobotModel.hip_yaw_limit``:
    the smaller bound of the legs' most vertical hip joints; 0.6 rad on the bundled biped).

    The feet's relative heading in double support is the heading change of a step; with the
    base at their mean heading each hip turns through half of it. The gait checks allow a
    change up to the whole bound, so half the joint's range is left for the swing leg and the
    torso's tracking. None when the model has no such joint with a range (nothing is checked).
    """
    return robot.hip_yaw_limit


def _yaw_joints(robot: RobotModel) -> str:
    return "/".join(robot.hip_yaw_joints) or "hip yaw joints"


@dataclass(frozen=True)
class _StepProblem:
    """Why a planned step cannot be taken: its number (1-based), the landing's coordinate to
    blame ("x", "y" or "yaw") and what is wrong."""

    step: int
    coordinate: str
    problem: str


def _stance_extension(leg: LegGeometry, side: int, left, left_yaw, right, right_yaw) -> float:
    """Hip-to-ankle distance [m] of the ``side`` leg (+1 left) in a double-support stance of
    turned feet: the COM midway between the soles, the base at their mean heading."""
    heading = 0.5 * (left_yaw + right_yaw)
    mid = 0.5 * (np.asarray(left[:2]) + np.asarray(right[:2]))
    sole, yaw = (left, left_yaw) if side > 0 else (right, right_yaw)
    gap = leg.ankle_point(np.asarray(sole[:2]), yaw, side) - leg.hip_point(mid, heading, side)
    return leg.hip_to_ankle(float(gap[0]), float(gap[1]))


def _plan_problem(
    plan, steps, foot_length: float, foot_width: float, robot: RobotModel
) -> _StepProblem | None:
    """The first of ``steps`` (1-based) of a footstep plan that cannot be taken, else None.

    Each landing is checked against the foot it lands beside (the stance foot), in that foot's
    frame: its heading change within the hips' yaw range (``hip_yaw_limit``), its centre on its
    own side of the stance foot, the soles (rectangles of ``foot_length`` x ``foot_width``)
    apart at touch-down and all along the swing from lift-off (``swing_clearance``), and the
    double-support stance within the legs' reach.
    """
    limit = hip_yaw_limit(robot)
    legs = {side: leg_geometry(robot, side) for side in ("left", "right")}
    for k in steps:
        side = int(plan.swing_side[k - 1])
        name = "left" if side == LEFT else "right"
        stance, stance_yaw = plan.foot_at_phase_start(k, -side), plan.yaw_at_phase_start(k, -side)
        lift, lift_yaw = plan.foot_at_phase_start(k, side), plan.yaw_at_phase_start(k, side)
        land, land_yaw = plan.landings[k - 1], float(plan.landing_yaws[k - 1])
        turn = land_yaw - stance_yaw
        if limit is not None and abs(turn) > limit + GEOMETRY_TOLERANCE:
            return _StepProblem(
                k,
                "yaw",
                f"heading change {math.degrees(turn):.1f} deg from the stance foot is beyond the "
                f"hips' yaw range (+-{math.degrees(limit):.1f} deg, {_yaw_joints(robot)} "
                f"of {_robot_file(robot)}); allowed: within +-{math.degrees(limit):.1f} deg of the "
                f"stance foot's heading {math.degrees(stance_yaw):.1f} deg",
            )
        c, s_ = math.cos(stance_yaw), math.sin(stance_yaw)
        d = land - stance
        lateral = -s_ * d[0] + c * d[1]  # the landing's offset, stance foot frame
        if side * lateral <= 0.0:
            return _StepProblem(
                k,
                "y",
                f"the {name} foot would be placed through the other one: its centre lands "
                f"{abs(lateral):.3f} m to the {'right' if side == LEFT else 'left'} of the "
                f"stance foot's centre line (stance foot frame); it must land on its own side",
            )
        gap = sole_clearance(stance, stance_yaw, land, land_yaw, foot_length, foot_width)
        if gap < -GEOMETRY_TOLERANCE:
            return _StepProblem(
                k,
                "y",
                f"feet would collide: the {name} sole overlaps the stance sole by {-gap:.3f} m "
                f"at touch-down (soles {foot_length:g} x {foot_width:g} m, robot.foot_length x "
                f"robot.foot_width, in the stance foot's frame)",
            )
        sweep, where = swing_clearance(
            stance, stance_yaw, lift, lift_yaw, land, land_yaw, foot_length, foot_width
        )
        if sweep < -GEOMETRY_TOLERANCE:
            return _StepProblem(
                k,
                "y",
                f"feet would collide: the {name} sole's swing passes {-sweep:.3f} m into the "
                f"stance sole {100 * where:.0f} % of the way from lift-off (soles "
                f"{foot_length:g} x {foot_width:g} m, in the stance foot's frame)",
            )
        left, right = (land, stance) if side == LEFT else (stance, land)
        left_yaw, right_yaw = (land_yaw, stance_yaw) if side == LEFT else (stance_yaw, land_yaw)
        for leg_side, leg in legs.items():
            sign = 1 if leg_side == "left" else -1
            extension = _stance_extension(leg, sign, left, left_yaw, right, right_yaw)
            if extension > leg.reach + GEOMETRY_TOLERANCE:
                return _StepProblem(
                    k,
                    "x" if abs(d[0]) >= abs(d[1]) else "y",
                    f"step beyond the leg's reach: in double support the hip-to-ankle distance "
                    f"would be {extension:.3f} m, {_leg_facts(leg, leg_side, robot)}",
                )
    return None


def _turn_steps(n: int) -> list[int]:
    """The steps of an arc that differ: the first (from the feet side by side), one with each
    foot swinging from a full stride, and the last two (closing the feet). The others are
    congruent to one of these, turned and moved along the arc."""
    return sorted({k for k in (1, 2, 3, n - 1, n) if 1 <= k <= n})


def _check_turn(s: Scenario, robot: RobotModel, where: str) -> None:
    """Refuse an arc or turn in place whose feet would collide, cross, or need more hip yaw or
    leg than the model has."""
    g, r = s.gait, s.robot
    limit = hip_yaw_limit(robot)
    if limit is not None and math.radians(abs(g.turn)) > limit + GEOMETRY_TOLERANCE:
        raise ScenarioError(
            where,
            "gait.turn",
            f"{g.turn:g} deg per step is beyond the hips' yaw range (+-"
            f"{math.degrees(limit):.1f} deg, {_yaw_joints(robot)} of {_robot_file(robot)}): "
            f"each step turns the feet that far apart; allowed: |turn| <= "
            f"{math.degrees(limit):.1f} deg",
        )
    steps = _turn_steps(g.steps)

    def problem(turn_deg: float) -> _StepProblem | None:
        plan = replace(s, gait=replace(g, turn=turn_deg)).footstep_plan()
        return _plan_problem(plan, steps, r.foot_length, r.foot_width, robot)

    found = problem(g.turn)
    if found is None:
        return
    # the sharpest turn this step allows (bisection; a turn of 0 passed the straight checks)
    ok, bad = 0.0, abs(g.turn)
    for _ in range(30):
        mid = 0.5 * (ok + bad)
        if problem(math.copysign(mid, g.turn)) is None:
            ok = mid
        else:
            bad = mid
    raise ScenarioError(
        where,
        "gait.turn",
        f"turn too sharp for the step: at {g.turn:g} deg per step (step_length "
        f"{g.step_length:g} m, step_lateral {g.step_lateral:g} m, step_width {g.step_width:g} m), "
        f"step {found.step}: {found.problem}; allowed: |turn| <= {ok:.1f} deg with these, or a "
        f"wider gait.step_width",
    )


@functools.lru_cache(maxsize=256)
def _planned_extensions(
    s: Scenario, robot: RobotModel
) -> tuple[tuple[float, int, str, float], tuple[float, int, str, float, float]]:
    """``_support_change_extensions`` and ``_swing_extensions`` of the walk's reference plan
    (made once: the loader's checks and the tests ask for the same scenario again)."""
    plan = reference_planner(s).plan(s.footstep_plan())
    return _support_change_extensions(plan, robot), _swing_extensions(plan, robot)


def _support_change_extensions(plan: Plan, robot: RobotModel) -> tuple[float, int, str, float]:
    """The longest hip-to-ankle distance of a foot on the floor at any support change of the
    walk's reference plan (touch-down and lift-off), with where it happens: (distance [m],
    the step (1-based) in whose phase it is, the leg, the time [s]).

    The double-support checks put the COM midway between the soles, where it crosses in the
    middle of a double support; at its start and end the COM is behind or ahead of that by how
    far it travels in half the double support (up to 9 cm on 0.27 m steps with 0.77 s of double
    support), and the leg that lands or lifts reaches that much further. Here the hips are
    where they are about the planned COM at home (``LegGeometry.hip_point``: at the model's hip
    height, ``hip_forward`` ahead along the plan's base heading and ``hip_lateral`` to each
    side), which is where the whole-body IK puts them up to the swing leg's share of the COM,
    and the ankles where they are about the soles (``ankle_point``).
    """
    legs = [(name, leg_geometry(robot, name)) for name in ("left", "right")]
    swing = plan.swing_side
    changes = np.flatnonzero(swing[1:] != swing[:-1]) + 1
    worst = (0.0, 0, "left", 0.0)
    for row in changes:
        for i in (row - 1, row):  # the last tick of one support and the first of the next
            com = plan.com[i]
            heading = float(plan.base_yaw[i])
            for (name, leg), foot, yaw, side in zip(
                legs, (plan.left_foot[i], plan.right_foot[i]),
                (plan.left_yaw[i], plan.right_yaw[i]), (1, -1), strict=True,
            ):  # fmt: skip
                if int(swing[i]) == side:  # the swing foot is not on the floor
                    continue
                hip = leg.hip_point(com, heading, side)
                gap = leg.ankle_point(foot[:2], float(yaw), side) - hip
                extension = leg.hip_to_ankle(float(gap[0]), float(gap[1]))
                if extension > worst[0]:
                    worst = (extension, int(plan.phase[i]), name, float(plan.time[i]))
    return worst


def _swing_extensions(plan: Plan, robot: RobotModel) -> tuple[float, int, str, float, float]:
    """The longest hip-to-ankle distance of a swing leg along its planned path, with where it
    happens: (distance [m], the step (1-based), the leg, the time [s], how far the planned COM
    is behind the swing sole then, along the walk's heading [m]).

    The hip is where ``_support_change_extensions`` puts it (at the planned COM, ``hip_lateral``
    to its side, at the model's hip height); the ankle is ``ankle_height`` above the swing sole,
    which is at its planned height. The swing foot is over its landing point
    ``HORIZONTAL_FRACTION`` of the way through the swing and then only comes down, while the COM
    of a slow step is still near the stance foot (the LIPM's COM moves off it as a cosh), so the
    swing leg can be asked for more than the support changes show: a long, slow, low step.
    """
    swing = plan.swing_side
    heading = plan.base_yaw
    along = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    worst = (0.0, 0, "left", 0.0, 0.0)
    for name, feet, yaws, side in (
        ("left", plan.left_foot, plan.left_yaw, 1),
        ("right", plan.right_foot, plan.right_yaw, -1),
    ):
        leg = leg_geometry(robot, name)
        rows = np.flatnonzero(swing == side)
        if rows.size == 0:
            continue
        hip = leg.hip_point(plan.com[rows], heading[rows], side)
        gap = leg.ankle_point(feet[rows, :2], yaws[rows], side) - hip
        extension = leg.hip_to_ankle(gap[:, 0], gap[:, 1], feet[rows, 2])
        i = int(np.argmax(extension))
        if extension[i] > worst[0]:
            row = rows[i]
            lag = float((feet[row, :2] - plan.com[row]) @ along[row])
            worst = (float(extension[i]), int(plan.phase[row]), name, float(plan.time[row]), lag)
    return worst


def _check_planned_reach(s: Scenario, robot: RobotModel, where: str) -> None:
    """Refuse a walk whose legs cannot reach their soles where its plan changes support, or
    whose swing leg cannot reach its sole along the planned swing."""
    (extension, step, side, time), swing = _planned_extensions(s, robot)
    swing_extension, swing_step, swing_side, swing_time, lag = swing
    step, swing_step = (min(max(k, 1), s.gait.steps) for k in (step, swing_step))
    checks = (
        (extension, step, side, lambda leg: (
            f"step beyond the leg's reach: where the support changes at t = {time:.3f} s (step "
            f"{step}) the planned COM is so far from the {side} sole that the hip-to-ankle "
            f"distance would be {extension:.3f} m, {_leg_facts(leg, side, robot)}; allowed: "
            f"a shorter step, a narrower step_width, or less double_support_duration (the COM "
            f"travels in it)"
        )),
        (swing_extension, swing_step, swing_side, lambda leg: (
            f"swing beyond the leg's reach: at t = {swing_time:.3f} s (step {swing_step}) the "
            f"{swing_side} swing foot is on its planned path {lag:.3f} m ahead of the planned "
            f"COM, and the hip-to-ankle distance would be {swing_extension:.3f} m, "
            f"{_leg_facts(leg, swing_side, robot)}; allowed: a shorter or narrower step, a "
            f"shorter step_duration (the COM of a slow step lags the swing foot more), or a "
            f"higher swing_height"
        )),
    )  # fmt: skip
    for distance, at_step, leg_side, problem in checks:
        leg = leg_geometry(robot, leg_side)
        if distance > leg.reach + GEOMETRY_TOLERANCE:
            field = f"footsteps.{at_step - 1}.x" if s.footsteps else "gait.step_length"
            raise ScenarioError(where, field, problem(leg))


def _check_footstep_list(s: Scenario, robot: RobotModel, where: str) -> None:
    """Refuse a footstep list whose steps the robot cannot take, naming footsteps.K and the
    coordinate: beyond the leg's reach, a foot placed through the other, a heading change
    beyond the hips' yaw range. The initial stance is step_width apart, facing +x."""
    r = s.robot
    plan = s.footstep_plan()
    for side in ("left", "right"):
        leg = leg_geometry(robot, side)
        stand = leg.extension(0.0, s.gait.step_width)
        if stand > leg.reach + GEOMETRY_TOLERANCE:
            raise ScenarioError(
                where,
                "gait.step_width",
                f"feet too far apart: standing step_width apart the hip-to-ankle distance is "
                f"{stand:.3f} m, {_leg_facts(leg, side, robot)}",
            )
    found = _plan_problem(plan, range(1, plan.steps + 1), r.foot_length, r.foot_width, robot)
    if found is not None:
        side = "left" if plan.swing_side[found.step - 1] == 1 else "right"
        raise ScenarioError(
            where,
            f"footsteps.{found.step - 1}.{found.coordinate}",
            f"step {found.step} ({side} foot): {found.problem}",
        )

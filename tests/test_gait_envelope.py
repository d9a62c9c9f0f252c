"""The gait envelope against the robot model: the legs as MuJoCo sees them, the worst stances as
the footstep planner makes them, and every gait inside the envelope accepted (but a swing its leg
cannot reach, ``tests/test_swing_reach.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.errors import ScenarioError
from walker.feasibility import leg_geometry, worst_leg_extension
from walker.planning import LEFT, plan_footsteps
from walker.scenario import Gait, load_scenario

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True)
FRAME_TOLERANCE = 1e-9  # [m] MuJoCo's forward kinematics vs the lengths read from the XML
PLAN_TOLERANCE = 1e-12  # [m] float rounding of the planner's sums
CONTROL_DT = 0.005  # [s] ten_steps' control period: step times are whole multiples of it
FOOT_WIDTH = 0.095  # [m] robot.foot_width in ten_steps (the default)
ROBOT = load_scenario("ten_steps").robot_model

# The envelope the robot walks in (durations as control ticks)
STEP_TICKS = (100, 400)  # step_duration 0.5 to 2.0 s
DOUBLE_SUPPORT_SHARE = 0.4  # double_support_duration up to 0.4 x step_duration
STEP_LENGTH = (-0.2, 0.3)  # [m]
STEP_LATERAL = 0.1  # [m] either way
STEP_WIDTH_MAX = 0.2  # [m], from the sole width
SWING_HEIGHT = (0.03, 0.12)  # [m]
STEPS = (1, 40)


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_subnormal=False)


@st.composite
def any_gait(draw: st.DrawFn) -> Gait:
    """A gait anywhere in the field ranges whose feet do not cross."""
    width = draw(_floats(0.001, 0.3))
    lateral = draw(_floats(-min(width, 0.15), min(width, 0.15)))
    return Gait(
        steps=draw(st.integers(1, 40)),
        step_length=draw(_floats(-0.3, 0.3)),
        step_lateral=lateral,
        step_width=width,
        first_swing=draw(st.sampled_from(["auto", "left", "right"])),
    )


def _planned_stances(g: Gait) -> list[tuple[np.ndarray, np.ndarray]]:
    """(left, right) sole centres of every double support ``plan_footsteps`` makes [m]."""
    plan = plan_footsteps(g.steps, g.step_length, g.step_lateral, g.step_width, g.first_swing)
    stances = [(plan.initial_left, plan.initial_right)]
    for k in range(1, plan.steps + 1):
        landed = plan.landings[k - 1]
        stance = plan.foot_at_phase_start(k, -int(plan.swing_side[k - 1]))
        stances.append((landed, stance) if plan.swing_side[k - 1] == LEFT else (stance, landed))
    return stances


@SETTINGS
@given(any_gait())
def test_the_checked_worst_case_is_the_planners_worst_double_support(g):
    leg = leg_geometry(ROBOT, "left")
    assert leg is not None
    stances = _planned_stances(g)
    planned = max(leg.extension(abs(lf[0] - rf[0]), lf[1] - rf[1]) for lf, rf in stances)
    gap = min(lf[1] - rf[1] for lf, rf in stances)  # left of right: the feet never cross
    checked = worst_leg_extension(g, leg)
    assert planned <= checked + PLAN_TOLERANCE
    assert gap >= g.step_width - abs(g.step_lateral) - PLAN_TOLERANCE
    if g.steps >= 3:  # both alternations of step_width +- step_lateral happen: the bound is met
        assert planned == pytest.approx(checked, abs=PLAN_TOLERANCE)
        assert gap == pytest.approx(g.step_width - abs(g.step_lateral), abs=PLAN_TOLERANCE)


@st.composite
def envelope_gaits(draw: st.DrawFn) -> dict[str, object]:
    """``--set`` overrides of a gait inside the envelope whose soles keep a sole width apart."""
    ticks = draw(st.integers(*STEP_TICKS))
    double_ticks = draw(st.integers(0, math.floor(DOUBLE_SUPPORT_SHARE * ticks)))
    width = draw(_floats(FOOT_WIDTH, STEP_WIDTH_MAX))
    room = min(STEP_LATERAL, width - FOOT_WIDTH)
    return {
        "gait.steps": draw(st.integers(*STEPS)),
        "gait.step_duration": ticks * CONTROL_DT,
        "gait.double_support_duration": double_ticks * CONTROL_DT,
        "gait.step_length": draw(_floats(*STEP_LENGTH)),
        "gait.step_lateral": draw(_floats(-room, room)),
        "gait.step_width": width,
        "gait.swing_height": draw(_floats(*SWING_HEIGHT)),
        "gait.first_swing": draw(st.sampled_from(["auto", "left", "right"])),
    }


@SETTINGS
@given(envelope_gaits())
def test_every_gait_inside_the_envelope_whose_feet_keep_apart_loads(overrides):
    # unless its swing leg is asked past its reach along the planned swing (a long, slow, low
    # step: tests/test_swing_reach.py), which the ranges alone do not rule out
    try:
        s = load_scenario("ten_steps", overrides)
    except ScenarioError as exc:
        assert "swing beyond the leg's reach" in str(exc), str(exc)
        return
    assert s.gait.step_width == overrides["gait.step_width"]
    assert s.gait.step_lateral == overrides["gait.step_lateral"]
    assert s.robot.foot_width == FOOT_WIDTH


def test_the_envelope_corners_load():
    for length in STEP_LENGTH:
        for lateral in (-STEP_LATERAL, STEP_LATERAL):
            overrides = {"gait.step_length": length, "gait.step_lateral": lateral}
            s = load_scenario("ten_steps", {**overrides, "gait.step_width": STEP_WIDTH_MAX})
            assert s.gait.step_length == length

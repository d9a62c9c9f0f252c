"""Turning, sampled: arcs (``gait.turn``) and explicit footstep lists drawn across the gait
envelope walk on the full body within the envelope's criteria (no fall, DCM tracking RMS at most
15 mm per plane, every foot within 15 mm of its planned landing).

The bundled turns (``turn_in_place_90``, ``circle``, ``footstep_list``) are three points; these
are their neighbourhood. Arcs: the envelope's lattices (``tests/test_envelope_walks.py``) with a
turn per step up to the hips' yaw range (+-34 degrees). Footstep lists: 2 to 20 steps, each
landing beside the foot it steps from, turned from it by up to +-30 degrees, 0.1-0.2 m across
and -0.2 to 0.3 m along (at most 0.5 m/s), with the envelope's step and double-support
durations. Plans the loader refuses (soles that would overlap on the way or at touch-down, a
heading change beyond the hips' range, a stance out of the legs' reach) are bad input, tested in
``tests/planning/test_footsteps.py`` and ``tests/test_scenario.py``; they are not counted here.
Derandomized, with hypothesis pinned, so CI draws the same plans every time; a failing plan is
reported as drawn, not shrunk.

The fastest sharp arcs are where the soles' grip runs out (docs/turning.md): the ground's yaw
moment about the CoP is all that turns the body, and a sole gives at most friction x weight x its
0.11 m corner radius, 32.6 N m. The base turns over the whole step (``Plan.heading``), so SD 0.5 s,
32.3 degrees a step, SL 0.18 m asks for a planned yaw-momentum rate of 23 N m, and it walks; a base
turned with the swing foot (the soles' mean heading) would ask for 30 N m, and its inner stance
foot would spin.
``test_the_fast_sharp_arc_walks_within_the_criteria`` holds that case by name.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from sampling import lattice as _lattice
from sampling import walk_settings

from walker.envelope import ENVELOPE, meets_criteria
from walker.errors import ScenarioError
from walker.runner import run
from walker.scenario import load_scenario, scenario_from_dict

pytestmark = pytest.mark.slow
EXAMPLES = 10  # accepted plans per kind
MAX_TURN_DEG = 34.0  # the hips' yaw range is +-0.6 rad = 34.4 degrees
SETTINGS = walk_settings(EXAMPLES)


@st.composite
def _durations(draw: st.DrawFn) -> tuple[float, float]:
    e = ENVELOPE
    sd = draw(_lattice(*e.step_duration, e.duration_resolution))
    lo, hi = e.double_support_fraction
    return sd, draw(_lattice(lo * sd, hi * sd, e.duration_resolution))


@st.composite
def arcs(draw: st.DrawFn) -> list[str]:
    """``--set`` overrides of ``ten_steps`` for an arc anywhere in the envelope."""
    e = ENVELOPE
    sd, dsd = draw(_durations())
    reach = e.max_speed * sd
    sl = draw(_lattice(max(e.step_length[0], -reach), min(e.step_length[1], reach), 0.01))
    gait = {
        "steps": draw(st.integers(*e.steps)),
        "step_length": sl,
        "step_width": draw(_lattice(*e.step_width, 0.01)),
        "step_duration": sd,
        "double_support_duration": dsd,
        "swing_height": draw(_lattice(*e.swing_height, 0.01)),
        "turn": draw(_lattice(-MAX_TURN_DEG, MAX_TURN_DEG, 0.1)),
    }
    return [f"gait.{k}={v!r}" for k, v in gait.items()]


@st.composite
def footstep_lists(draw: st.DrawFn) -> dict:
    """A raw scenario with a ``[[footsteps]]`` list: each step turns the heading by up to 30
    degrees and lands beside the stance foot, ``length`` along and ``width`` across the new
    heading."""
    e = ENVELOPE
    sd, dsd = draw(_durations())
    width0 = draw(_lattice(0.1, 0.2, 0.01))
    side = draw(st.sampled_from((1, -1)))  # the first swing foot: left, right
    feet = {1: (0.0, width0 / 2), -1: (0.0, -width0 / 2)}
    heading = 0.0
    reach = min(e.step_length[1], e.max_speed * sd)
    steps, first = [], side
    for _ in range(draw(st.integers(2, 20))):
        heading += math.radians(draw(_lattice(-30.0, 30.0, 1.0)))
        length = draw(_lattice(e.step_length[0], reach, 0.01))
        width = draw(_lattice(0.1, 0.2, 0.01))
        c, s = math.cos(heading), math.sin(heading)
        x0, y0 = feet[-side]
        x, y = x0 + c * length - s * side * width, y0 + s * length + c * side * width
        feet[side] = (x, y)
        steps.append({"x": round(x, 3), "y": round(y, 3), "yaw": round(math.degrees(heading), 1)})
        side = -side
    gait = {
        "step_width": width0,
        "step_duration": sd,
        "double_support_duration": dsd,
        "first_swing": "left" if first == 1 else "right",
    }
    return {"description": "a sampled footstep list", "gait": gait, "footsteps": steps}


def _walks_within_the_criteria(scenario) -> None:
    s = run(scenario, backend="mujoco").summary
    assert s["status"] == "ok", (s["status"], s["fall_time_s"], s["failure_reason"])
    assert meets_criteria(s), (s["rms_dcm_error_m"], s["max_landing_error_m"])


@SETTINGS
@given(overrides=arcs())
def test_every_accepted_arc_walks_within_the_criteria_on_the_full_body(overrides):
    try:
        scenario = load_scenario("ten_steps", overrides)
    except ScenarioError:
        assume(False)
    _walks_within_the_criteria(scenario)


@SETTINGS
@given(raw=footstep_lists())
def test_every_accepted_footstep_list_walks_within_the_criteria_on_the_full_body(raw):
    try:
        scenario = scenario_from_dict(raw, "<sampled footstep list>", "sampled")
    except ScenarioError:
        assume(False)
    _walks_within_the_criteria(scenario)


def test_the_fast_sharp_arc_walks_within_the_criteria():
    """SD 0.5 s, 0.18 s of double support, SL 0.18 m, SW 0.17 m, 32.3 degrees a step, 21 steps
    (1.9 turns in 11.5 s of walking): the sharpest fast arc of the turning sample
    (docs/turning.md). With the base turned with the swing foot it falls, its stance soles
    spinning."""
    overrides = [
        "gait.step_duration=0.5", "gait.double_support_duration=0.18", "gait.step_length=0.18",
        "gait.step_width=0.17", "gait.turn=32.3", "gait.steps=21",
    ]  # fmt: skip
    _walks_within_the_criteria(load_scenario("ten_steps", overrides))

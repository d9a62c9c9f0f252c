"""Closed-loop walking on the reduced LIPM backend."""

import numpy as np
import pytest
from turning import TURN_SCENARIOS, check_turning_walk

from walker import bundled_scenarios, load_scenario, run
from walker.results import format_summary

DCM_RMS_LIMIT = 0.005  # [m] per plane, ten_steps on lipm
ESTIMATE_FRACTION = 0.5  # the Kalman estimate error must be under half the raw noise
FORCE_RESOLUTION = 25.0  # [N] bisection resolution of the threshold search


def test_ten_steps_tracks_the_dcm_reference_within_five_millimetres():
    s = run(load_scenario("ten_steps"), "lipm").summary
    assert s["status"] == "ok" and s["steps_taken"] == 10
    assert s["rms_dcm_error_m"]["x"] < DCM_RMS_LIMIT
    assert s["rms_dcm_error_m"]["y"] < DCM_RMS_LIMIT
    assert not s["zmp_demand_left_support"]


@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_every_bundled_scenario_completes_without_a_fall(name):
    s = run(load_scenario(name), "lipm").summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == s["steps_planned"]


def test_kalman_estimate_is_well_below_the_raw_measurement_noise():
    r = run(load_scenario("noise"), "lipm")
    est = r.summary["rms_dcm_estimate_error_m"]
    raw = r.summary["rms_dcm_measurement_error_m"]
    for axis in "xy":
        assert raw[axis] > 0.015  # the noise really is there
        assert est[axis] < ESTIMATE_FRACTION * raw[axis]


def test_the_same_seed_gives_the_same_log_and_another_seed_does_not():
    a = run(load_scenario("noise"), "lipm", seed=7).log
    b = run(load_scenario("noise"), "lipm", seed=7).log
    c = run(load_scenario("noise"), "lipm", seed=8).log
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["com_measured"], c["com_measured"])


def test_a_push_far_beyond_the_bound_is_reported_as_a_fall():
    s = run(load_scenario("push_forward_90", ["pushes.0.force=[3000,0,0]"]), "lipm").summary
    assert s["fell"] and s["status"] == "fell"
    assert 2.5 < s["fall_time_s"] < 5.0


def _survives(force: float, step_adjustment: bool) -> bool:
    sets = [
        f"pushes.0.force=[{force},0,0]",
        f"step_adjustment.enabled={str(step_adjustment).lower()}",
    ]
    return not run(load_scenario("push_forward_90", sets), "lipm").fell


def _threshold(step_adjustment: bool) -> float:
    lo, hi = 0.0, 2000.0
    assert _survives(lo, step_adjustment) and not _survives(hi, step_adjustment)
    while hi - lo > FORCE_RESOLUTION:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _survives(mid, step_adjustment) else (lo, mid)
    return lo


@pytest.mark.slow
def test_step_adjustment_survives_a_stronger_mid_step_push_than_fixed_footsteps():
    fixed = _threshold(False)
    adjusted = _threshold(True)
    assert adjusted > fixed + FORCE_RESOLUTION
    # the physics bound for fixed footsteps (ENGINEERING.md) is about 940 N for 10 ms
    assert fixed < 1000.0


@pytest.mark.parametrize("name", TURN_SCENARIOS)
def test_the_turning_scenarios_walk_and_end_facing_where_they_planned(name):
    r = run(load_scenario(name), "lipm")
    check_turning_walk(r.summary)
    # on lipm the headings are the plan's: the base ends as the plan does
    assert r.summary["final_heading_deg"] == pytest.approx(r.summary["planned_final_heading_deg"])
    np.testing.assert_array_equal(r.log["heading"], r.log["heading_reference"])
    planned = r.summary["planned_final_heading_deg"]
    assert f"final heading {planned:.1f} deg (planned {planned:.1f} deg)" in format_summary(
        r.summary
    )


def test_a_straight_walk_prints_no_heading_line():
    s = run(load_scenario("ten_steps", ["gait.steps=2"]), "lipm").summary
    assert not s["plan_turns"] and s["final_heading_error_deg"] == 0.0
    assert "heading" not in format_summary(s)


def test_many_pushes_print_as_one_line_and_a_few_one_line_each():
    pushes = ", ".join(
        f"{{time={2.5 + 0.005 * i:.3f}, duration=0.005, force=[20.0, 0.0, 0.0]}}" for i in range(8)
    )
    s = run(load_scenario("ten_steps", ["gait.steps=3", f"pushes=[{pushes}]"]), "lipm").summary
    text = format_summary(s)
    assert len(s["pushes"]) == 8 and "push at" not in text
    assert "8 pushes from 2.500 to 2.540 s: peak 20 N, impulse 0.800 N s in all" in text
    few = dict(s, pushes=s["pushes"][:2])
    assert format_summary(few).count("push at") == 2

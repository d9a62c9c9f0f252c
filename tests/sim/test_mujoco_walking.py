"""The full-body biped in MuJoCo, closed loop: the issue's acceptance figures, measured."""

import functools
import math

import numpy as np
import pytest
from turning import TURN_SCENARIOS, check_turning_walk

from walker import bundled_scenarios, load_scenario, run
from walker.control import SupportPolygon, foot_corners
from walker.interfaces import PushSchedule
from walker.scenario import Push
from walker.sim.mujoco_backend import MujocoRobot
from walker.sim.mujoco_model import PAYLOAD_HEIGHT

pytestmark = pytest.mark.xdist_group("test_mujoco_walking")  # its module fixtures once

LANDING_LIMIT = 0.01  # [m] every foot lands within 1 cm of its planned point
DCM_RMS_LIMIT = 0.01  # [m] per plane
COP_TOLERANCE = 1e-3  # [m] contact-point CoP vs the hull of the soles
COM_HEIGHT_TOLERANCE = 0.01  # [m]
# The ankles' CoP control: measured ZMP vs desired, RMS away from the support switches [m]. About
# 3 mm (x) and 2 mm (y); with the ankle servos' damping left implicit (a pure torque mode) it is
# about 15 mm and 3 mm, the foot rocking from edge to edge.
COP_TRACKING_RMS = (0.005, 0.0025)
SWITCH_WINDOW = 0.06  # [s] either side of a touch-down or lift-off: the impacts
MAX_HEADING_LAG_DEG = 5.0  # [deg] the base heading against the plan's, at every tick


@functools.cache
def _bundled(name: str):
    """A bundled scenario's full-body run, once per worker process: the tests of this module
    (one xdist group) that walk the same scenario as it is share the run (deterministic)."""
    return run(load_scenario(name), "mujoco")


@pytest.fixture(scope="module")
def ten_steps():
    return _bundled("ten_steps")


@pytest.mark.slow
def test_ten_steps_walks_on_the_full_body_and_lands_every_foot_within_a_centimetre(ten_steps):
    s = ten_steps.summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == 10
    assert len(s["landing_errors_m"]) == 10
    assert max(s["landing_errors_m"]) < LANDING_LIMIT
    assert s["rms_dcm_error_m"]["x"] < DCM_RMS_LIMIT
    assert s["rms_dcm_error_m"]["y"] < DCM_RMS_LIMIT
    assert np.isfinite(s["rms_zmp_measured_vs_desired_m"]["x"])


@pytest.mark.slow
def test_the_ankles_put_the_measured_zmp_where_the_controller_asks(ten_steps):
    log = ten_steps.log
    t = log["time"]
    switches = t[np.flatnonzero(np.diff(log["swing_side"]) != 0) + 1]
    calm = (t > 0.1) & np.all(np.abs(t[:, None] - switches[None, :]) >= SWITCH_WINDOW, axis=1)
    assert calm.mean() > 0.7  # most of the walk is compared
    err = log["zmp_measured"][calm] - log["zmp_desired"][calm]
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] < COP_TRACKING_RMS[0] and rms[1] < COP_TRACKING_RMS[1], rms


@pytest.mark.slow
def test_the_measured_zmp_stays_inside_the_feet_in_contact(ten_steps):
    log = ten_steps.log
    for i in range(0, log["time"].size, 5):
        feet = []
        swing = log["swing_side"][i]
        if swing != 1:
            feet.append(foot_corners(log["left_foot"][i, :2], 0.2, 0.095))
        if swing != -1:
            feet.append(foot_corners(log["right_foot"][i, :2], 0.2, 0.095))
        hull = SupportPolygon.from_points(
            np.vstack(
                feet
                + [
                    foot_corners(log["left_foot"][i, :2], 0.2, 0.095),
                    foot_corners(log["right_foot"][i, :2], 0.2, 0.095),
                ]
            )
        )
        assert hull.distance_outside(log["zmp_measured"][i]) < COP_TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_every_bundled_scenario_completes_on_the_full_body(name):
    s = _bundled(name).summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == s["steps_planned"]
    if name in ("step_adjust_push_120", "humanoid_step_adjust_push"):
        assert s["step_adjustments"]["steps_adjusted"]


def test_a_push_at_the_com_is_a_force_on_the_base_with_the_torque_that_moves_it_to_the_com():
    s = load_scenario("ten_steps")
    b = MujocoRobot(s)
    b.reset()
    sched = PushSchedule(
        (Push(time=0.0, duration=0.01, force=(100.0, -20.0, 0.0)),), s.simulation.dt
    )
    b._apply_pushes(sched, 0)
    d, base = b.data, b._base
    wrench = d.xfrc_applied[base]
    np.testing.assert_allclose(wrench[:3], [100.0, -20.0, 0.0])
    lever = d.subtree_com[base] - d.xipos[base]
    np.testing.assert_allclose(wrench[3:], np.cross(lever, [100.0, -20.0, 0.0]), atol=1e-12)
    b._apply_pushes(sched, 10)  # past the 10-step window
    assert not np.any(d.xfrc_applied)
    assert sched.windows[0].impulse[0] == pytest.approx(1.0, abs=1e-12)


def test_the_com_height_error_scenario_carries_a_payload_that_lifts_the_real_com_to_1_2_m():
    s = load_scenario("com_height_error")
    b = MujocoRobot(s)
    b.reset()
    com = b.data.subtree_com[b._base]
    assert com[2] == pytest.approx(1.2, abs=COM_HEIGHT_TOLERANCE)
    assert b.payload_mass > 0 and b.model.body("payload").id > 0
    assert b.data.xipos[b.model.body("payload").id][2] == pytest.approx(PAYLOAD_HEIGHT, abs=0.02)


@pytest.mark.slow
def test_a_push_far_beyond_the_bound_ends_the_full_body_run_as_a_fall():
    s = run(load_scenario("push_forward_90", ["pushes.0.force=[3000,0,0]"]), "mujoco").summary
    assert s["status"] == "fell" and s["fell"]
    assert 2.5 < s["fall_time_s"] < 6.0


@pytest.mark.slow
def test_a_swing_foot_brought_down_early_by_a_push_starts_the_double_support_when_it_lands():
    # LQG alone, 650 N forward-right 0.125 s before step 2's planned touch-down: the leaning body
    # brings the right foot down 65 ms early, carrying most of the weight. (Without detection
    # the walk survives 600 N of this push, with it 675 N.)
    angle = -math.pi / 4
    sets = [
        "step_adjustment.enabled=false",
        "pushes.0.time=2.875",
        "pushes.0.duration=0.01",
        f"pushes.0.force=[{650 * math.cos(angle)!r}, {650 * math.sin(angle)!r}, 0.0]",
    ]
    r = run(load_scenario("ten_steps", sets), "mujoco")
    s = r.summary
    assert s["status"] == "ok", s["failure_reason"]
    (when, step, early), *_ = s["early_touchdowns"]
    assert step == 2 and 2.885 <= when < 3.0 and early == pytest.approx(3.0 - when, abs=1e-9)
    assert r.log["landing_times"][1] == pytest.approx(when, abs=1e-9)  # the plan's switch
    # the same push with the plan calling the landed foot the swing foot until 3.0 s: the load on
    # it is a ZMP on a foot the LQG does not count on, and the DCM leaves the new stance foot
    blind = run(
        load_scenario("ten_steps", [*sets, "controller.touchdown_force=0"]), "mujoco"
    ).summary
    assert blind["status"] == "fell"


@pytest.mark.slow
def test_the_full_body_run_is_deterministic():
    sets = ["gait.steps=2", "simulation.settle_time=0.5"]
    a = run(load_scenario("noise", sets), "mujoco", seed=3).log
    b = run(load_scenario("noise", sets), "mujoco", seed=3).log
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_noise_scenario_walks_with_every_seed_the_readme_names(seed):
    s = run(load_scenario("noise"), "mujoco", seed=seed).summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == 10


@pytest.mark.slow
def test_a_forty_step_walk_completes_on_the_full_body():
    s = run(load_scenario("ten_steps", ["gait.steps=40"]), "mujoco").summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == 40
    assert max(s["landing_errors_m"]) < LANDING_LIMIT


@pytest.mark.slow
@pytest.mark.parametrize("name", TURN_SCENARIOS)
def test_the_turning_scenarios_walk_on_the_full_body_and_land_on_their_plan(name):
    """Every foot within 1 cm and 2 deg of its plan, the base within 2 deg at the end."""
    r = _bundled(name)
    check_turning_walk(r.summary)
    # the base did turn: its heading followed the plan's all the way round
    heading_error = np.degrees(np.abs(r.log["heading"] - r.log["heading_reference"]))
    assert heading_error.max() < MAX_HEADING_LAG_DEG, heading_error.max()

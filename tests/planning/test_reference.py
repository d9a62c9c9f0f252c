import math

import numpy as np
import pytest

from walker.control.lipm import omega_for_height
from walker.planning import ReferencePlanner, plan_footsteps
from walker.planning.swing import HORIZONTAL_FRACTION, swing_yaw

OMEGA = omega_for_height(1.0)
DT = 0.005
BOUNDARY_TOL = 1e-9
STEADY_TOL = 1e-3  # continuous-mode boundaries vs midpoints in mid-walk [m]
WINDOW_TOL = 1e-4  # a 3-phase window vs the whole-walk plan [m]
ODE_TOL = 1e-6
FD_TOL = 1e-4  # the DCM's finite difference over one tick vs eq. (2)'s right-hand side [m/s]


def _planner(mode="continuous", dsd=0.0):
    return ReferencePlanner(OMEGA, 1.0, dsd, 0.05, DT, 3.0, mode)


def test_com_meets_its_boundary_values_at_every_step_end():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    for mode in ("continuous", "midpoint"):
        plan = _planner(mode).plan(fs)
        for k in range(fs.phases):
            np.testing.assert_allclose(plan.com[k * 200], plan.boundaries[k], atol=BOUNDARY_TOL)
            end = plan.com_phases[k].evaluate(np.array([k + 1.0]))[1][0]
            np.testing.assert_allclose(end, plan.boundaries[k + 1], atol=BOUNDARY_TOL)


def test_midpoint_mode_puts_the_com_halfway_between_successive_supports():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    plan = _planner("midpoint").plan(fs)
    sup = fs.supports()
    mids = 0.5 * (sup[:-1] + sup[1:])
    np.testing.assert_allclose(plan.boundaries[1:-1], mids, atol=BOUNDARY_TOL)


def test_continuous_mode_boundaries_converge_to_the_midpoints_in_steady_walking():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    plan = _planner("continuous").plan(fs)
    sup = fs.supports()
    mids = 0.5 * (sup[:-1] + sup[1:])
    np.testing.assert_allclose(plan.boundaries[4:9], mids[3:8], atol=STEADY_TOL)


@pytest.mark.parametrize("dsd", [0.0, 0.2])
def test_dcm_is_continuous_and_obeys_its_dynamics_along_the_whole_plan(dsd):
    fs = plan_footsteps(10, 0.2, 0.05, 0.1)
    plan = _planner("continuous", dsd).plan(fs)
    h = 1e-5
    for k, ph in enumerate(plan.com_phases):
        t = k + np.linspace(0.01, 0.99, 40)
        t = t[np.abs(t - (k + 1.0 - dsd)) > 2 * h]
        zmp, x, v = ph.evaluate(t)
        zeta = x + v / OMEGA  # eq. (2)
        _, xp, vp = ph.evaluate(t + h)
        _, xm, vm = ph.evaluate(t - h)
        dzeta = ((xp + vp / OMEGA) - (xm + vm / OMEGA)) / (2 * h)
        np.testing.assert_allclose(dzeta, OMEGA * (zeta - zmp), atol=1e-4)
        if k + 1 < len(plan.com_phases):  # continuous across the phase boundary
            _, xe, ve = ph.evaluate(np.array([k + 1.0]))
            _, xs, vs = plan.com_phases[k + 1].evaluate(np.array([k + 1.0]))
            np.testing.assert_allclose(xe + ve / OMEGA, xs + vs / OMEGA, atol=ODE_TOL)
    # the standing tail: the DCM is at rest on the final support
    np.testing.assert_allclose(plan.dcm[-300:], np.tile(fs.supports()[-1], (300, 1)), atol=ODE_TOL)


def test_midpoint_mode_dcm_jumps_at_the_first_step_as_documented():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    plan = _planner("midpoint").plan(fs)
    _, xe, ve = plan.com_phases[1].evaluate(np.array([2.0]))
    _, xs, vs = plan.com_phases[2].evaluate(np.array([2.0]))
    jump = abs((xs + vs / OMEGA) - (xe + ve / OMEGA))[0, 0]
    assert 0.005 < jump < 0.012  # the module docstring says about 9 mm


def test_a_short_window_reproduces_the_whole_walk_plan():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    planner = _planner()
    full = planner.plan(fs)
    start = 4 * 200
    window = planner.plan(fs, 4, 7, com_start=full.com[start])
    rows = slice(0, 200)  # the first phase of the window is what the controller uses
    np.testing.assert_allclose(window.com[rows], full.com[start : start + 200], atol=WINDOW_TOL)
    np.testing.assert_allclose(window.dcm[rows], full.dcm[start : start + 200], atol=WINDOW_TOL)
    assert window.time.size == 4 * 200  # bounded: 4 phases whatever the walk length


def test_swing_foot_lifts_to_the_step_height_and_lands_on_its_footstep():
    fs = plan_footsteps(4, 0.2, 0.0, 0.1)
    plan = _planner().plan(fs)
    phase1 = slice(200, 400)
    assert np.all(plan.swing_side[phase1] == 1)
    assert plan.left_foot[300, 2] == pytest.approx(0.05, abs=1e-9)
    np.testing.assert_allclose(plan.left_foot[400, :2], fs.landings[0], atol=1e-12)
    assert plan.left_foot[400, 2] == 0.0
    np.testing.assert_allclose(plan.right_foot[phase1, :2], np.tile([0.0, -0.05], (200, 1)))


def test_re_plans_that_reuse_remembered_swings_and_responses_match_a_fresh_planner_exactly():
    fs = plan_footsteps(6, 0.2, 0.0, 0.1)
    used = _planner()
    used.plan(fs)  # fills its memory
    for first in range(0, 6):
        if first == 3:
            fs.shift_from(4, np.array([0.03, -0.01]))  # an adjustment: new inputs, new results
        a = used.plan(fs, first, first + 3, com_start=np.array([0.01 * first, 0.0]))
        b = _planner().plan(fs, first, first + 3, com_start=np.array([0.01 * first, 0.0]))
        for name in ("zmp", "com", "dcm", "left_foot", "right_foot", "left_foot_velocity"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# -- step timing: a step whose single support is shortened or stretched ----------------------
def test_no_extra_ticks_plan_the_nominal_walk_to_the_bit():
    fs = plan_footsteps(6, 0.2, 0.05, 0.1)
    planner = _planner(dsd=0.2)
    a = planner.plan(fs)
    b = _planner(dsd=0.2).plan(fs, extra_ticks=np.zeros(6, dtype=np.int64))
    for name in ("time", "phase", "zmp", "com", "dcm", "left_foot", "right_foot", "swing_side"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize(("extra", "dsd"), [(-60, 0.0), (40, 0.0), (-60, 0.2)])
def test_a_retimed_step_shifts_every_later_phase_and_keeps_the_dcm_continuous(extra, dsd):
    fs = plan_footsteps(6, 0.2, 0.0, 0.1)
    planner = _planner(dsd=dsd)
    extra_ticks = np.zeros(6, dtype=np.int64)
    extra_ticks[1] = extra  # step 2 (phase 2)
    plan = planner.plan(fs, extra_ticks=extra_ticks)
    nominal = planner.plan(fs)
    ssd = int(round((1.0 - dsd) / DT)) + extra  # ticks of step 2's single support
    land = 400 + ssd  # step 2 starts at tick 400
    assert plan.time.size == nominal.time.size + extra
    np.testing.assert_array_equal(plan.phase[:400], nominal.phase[:400])
    assert np.all(plan.phase[400 : 600 + extra] == 2) and plan.phase[600 + extra] == 3
    # the swing foot is in the air until the new touch-down, on its footstep from then on
    assert np.all(plan.swing_side[400:land] == -1) and plan.swing_side[land] != -1
    np.testing.assert_allclose(plan.right_foot[land, :2], fs.landings[1], atol=1e-12)
    assert plan.right_foot[land - 1, 2] > 0.0 and plan.right_foot[land, 2] == 0.0
    # eq. (4) on the stance foot for the new single support, then the next one
    np.testing.assert_allclose(plan.zmp[400:land], np.tile(fs.support(2), (ssd, 1)), atol=1e-12)
    np.testing.assert_allclose(plan.zmp[600 + extra], fs.support(3), atol=1e-12)
    # every later phase is the nominal one, that many ticks later
    later = slice(600 + extra, None)
    np.testing.assert_allclose(plan.zmp[later], nominal.zmp[600:], atol=1e-12)
    np.testing.assert_allclose(plan.left_foot[later], nominal.left_foot[600:], atol=1e-9)
    # the DCM obeys its dynamics (eq. 2) and is continuous across the moved boundaries
    dzeta = np.diff(plan.dcm, axis=0) / DT
    mid = 0.5 * (plan.dcm[1:] + plan.dcm[:-1]) - 0.5 * (plan.zmp[1:] + plan.zmp[:-1])
    steady = np.all(np.abs(np.diff(plan.zmp, axis=0)) < 1e-3, axis=1)  # not where the ZMP jumps
    np.testing.assert_allclose(dzeta[steady], OMEGA * mid[steady], atol=FD_TOL)
    assert np.max(np.abs(np.diff(plan.dcm, axis=0))) < 0.01  # no jump: 10 mm a tick at most


def test_phase_starts_move_by_the_extra_ticks_of_earlier_steps():
    fs = plan_footsteps(3, 0.2, 0.0, 0.1)
    starts = _planner().phase_starts(fs, np.array([10, -20, 0]))
    np.testing.assert_array_equal(starts, [0, 200, 410, 590, 790, 990])
    assert _planner().total_ticks(fs, np.array([10, -20, 0])) == 990 + 600


# -- the swing foot's heading ----------------------------------------------------------------
def test_the_swing_heading_moves_smoothly_with_zero_rate_at_lift_off_and_when_it_points_home():
    t_lift, t_land, yaw0, yaw1 = 1.0, 1.8, 0.1, 0.6
    t_over = t_lift + HORIZONTAL_FRACTION * (t_land - t_lift)  # the swing is over its landing
    yaw, rate = swing_yaw(np.array([t_lift, t_over, t_land]), t_lift, t_land, yaw0, yaw1)
    np.testing.assert_allclose(yaw, [yaw0, yaw1, yaw1], atol=1e-15)
    np.testing.assert_allclose(rate, 0.0, atol=1e-15)
    # the smooth step 3 s^2 - 2 s^3: half-way at the middle, the peak rate 1.5 (yaw1 - yaw0) / T
    mid = 0.5 * (t_lift + t_over)
    yaw, rate = swing_yaw(np.array([mid]), t_lift, t_land, yaw0, yaw1)
    assert yaw[0] == pytest.approx(0.5 * (yaw0 + yaw1), abs=1e-15)
    assert rate[0] == pytest.approx(1.5 * (yaw1 - yaw0) / (t_over - t_lift), rel=1e-12)
    t = np.linspace(t_lift, t_land, 500)
    yaw, rate = swing_yaw(t, t_lift, t_land, yaw0, yaw1)
    assert np.all(np.diff(yaw) >= 0.0)  # monotonic: no overshoot
    # the rate is the derivative of the heading (central differences)
    np.testing.assert_allclose(np.gradient(yaw, t)[1:-1], rate[1:-1], atol=2e-2)


def test_a_turning_plan_turns_each_swing_sole_from_its_last_heading_to_its_landing_one():
    theta = math.radians(15.0)
    fs = plan_footsteps(5, 0.0, 0.0, 0.15, turn=theta)
    plan = _planner().plan(fs)
    tpp = int(round(1.0 / DT))
    for k in range(1, fs.steps + 1):
        side = fs.swing_side[k - 1]
        swing = plan.left_yaw if side == 1 else plan.right_yaw
        stance = plan.right_yaw if side == 1 else plan.left_yaw
        rows = slice(k * tpp, (k + 1) * tpp)
        assert swing[k * tpp] == fs.yaw_at_phase_start(k, side)  # lift-off
        assert swing[(k + 1) * tpp - 1] == fs.landing_yaws[k - 1]  # down, and then stays
        np.testing.assert_array_equal(stance[rows], fs.yaw_at_phase_start(k, -side))
        # zero rate at both ends: the first and last changes are O(dt^2) of the turn
        change = np.abs(np.diff(swing[rows]))
        turn = abs(fs.landing_yaws[k - 1] - fs.yaw_at_phase_start(k, side))
        if turn:
            assert change[0] < 1e-3 * turn and change[-1] == 0.0
    assert plan.heading[-1] == pytest.approx(fs.final_heading(), abs=1e-15)
    assert plan.heading[-1] == pytest.approx(4 * theta, abs=1e-12)


def _mean_at_phase_start(fs, k):
    return 0.5 * (fs.yaw_at_phase_start(k, 1) + fs.yaw_at_phase_start(k, -1))


@pytest.mark.parametrize("dsd", [0.0, 0.3])
def test_the_base_turns_over_the_whole_step_with_the_smooth_step(dsd):
    """Unbounded (no base_yaw_range): in step k the base heading goes from the soles' mean at
    the step's start to their mean at its end with h(s) = 3 s^2 - 2 s^3, s over the whole step
    (single and double support); standing it is the soles' mean."""
    theta = math.radians(20.0)
    fs = plan_footsteps(5, 0.1, 0.0, 0.15, turn=theta)
    plan = _planner(dsd=dsd).plan(fs)
    tpp = int(round(1.0 / DT))
    mean = 0.5 * (plan.left_yaw + plan.right_yaw)
    np.testing.assert_array_equal(plan.heading[:tpp], mean[:tpp])  # the first, standing phase
    tail = (fs.steps + 1) * tpp
    np.testing.assert_array_equal(plan.heading[tail:], mean[tail:])  # the closing phase, settling
    turns = []
    for k in range(1, fs.steps + 1):
        rows = slice(k * tpp, (k + 1) * tpp)
        start, end = _mean_at_phase_start(fs, k), _mean_at_phase_start(fs, k + 1)
        turns.append(abs(end - start))
        s = (plan.time[rows] - k * 1.0) / 1.0
        np.testing.assert_allclose(
            plan.heading[rows], start + (end - start) * (3 * s**2 - 2 * s**3), atol=1e-12
        )
    # continuous across every phase boundary, with zero rate there: the steps join smoothly
    change = np.abs(np.diff(plan.heading))
    assert change.max() <= 1.5 * max(turns) * DT / 1.0 + 1e-12  # the smooth step's peak rate
    assert change[tpp - 1] == 0.0 and change[2 * tpp - 1] < 1e-4 * theta


def test_a_straight_plan_keeps_the_base_at_the_soles_mean_to_the_bit():
    fs = plan_footsteps(4, 0.2, 0.0, 0.1)
    plan = ReferencePlanner(OMEGA, 1.0, 0.2, 0.05, DT, 1.0, base_yaw_range=0.5).plan(fs)
    np.testing.assert_array_equal(plan.heading, 0.5 * (plan.left_yaw + plan.right_yaw))


@pytest.mark.parametrize("turn_deg", [10.0, 25.0, 34.0])
@pytest.mark.parametrize("ssd_share", [0.5, 1.0])
def test_a_bounded_base_turns_no_hip_beyond_the_range_and_stays_smooth(turn_deg, ssd_share):
    """With base_yaw_range r: every tick's heading is within r of both soles' headings, and each
    step's heading is one blend (0-1) between the soles' mean and the smooth turn, so it has no
    kink: the largest change a tick is at most that of the mean or of the smooth turn."""
    theta = math.radians(turn_deg)
    r = 0.9 * 0.6
    fs = plan_footsteps(6, 0.15, 0.0, 0.17, turn=theta)
    sd = 0.5
    planner = ReferencePlanner(OMEGA, sd, sd * (1 - ssd_share), 0.05, DT, 1.0, base_yaw_range=r)
    plan = planner.plan(fs)
    free = ReferencePlanner(OMEGA, sd, sd * (1 - ssd_share), 0.05, DT, 1.0).plan(fs)
    mean = 0.5 * (plan.left_yaw + plan.right_yaw)
    for foot in (plan.left_yaw, plan.right_yaw):
        assert np.abs(foot - plan.heading).max() <= r + 1e-12
    tpp = int(round(sd / DT))
    for k in range(1, fs.steps + 1):
        rows = slice(k * tpp, (k + 1) * tpp)
        moving = np.abs(free.heading[rows] - mean[rows]) > 1e-9
        blend = (plan.heading[rows] - mean[rows])[moving] / (free.heading[rows] - mean[rows])[
            moving
        ]
        np.testing.assert_allclose(blend, blend[0], atol=1e-9)  # one number per step
        assert 0.0 <= blend[0] <= 1.0 + 1e-12
    step = np.abs(np.diff(plan.heading)).max()
    assert step <= max(np.abs(np.diff(mean)).max(), np.abs(np.diff(free.heading)).max()) + 1e-12

"""The step-timing QP (Khadiv et al. 2020) against analytic answers."""

import math
from dataclasses import replace

import numpy as np
import pytest

from walker.control import omega_for_height
from walker.control.step_timing import (
    CHORD_SPACING,
    NextStep,
    StepTimingProblem,
    StepTimingWeights,
    solve_step_timing,
)

OMEGA = omega_for_height(1.0)
SOLVER_TOL = 1e-7  # daqp's answer vs the closed form [m, and tau units]
WEIGHTS = StepTimingWeights(landing=1.0, timing=0.1, offset=10.0)
STANCE = np.array([0.2, 0.05])
LANDING = np.array([0.4, -0.05])  # u_nom
OFFSET = np.array([0.009, 0.03])  # b_nom
T_NOM = 0.5  # [s] left in the step
REACH = np.array([0.1, 0.1])


def _nominal_dcm(time_left=T_NOM):
    """The DCM now from which the ZMP held on the stance foot reaches u_nom + b_nom on time."""
    return STANCE + (LANDING + OFFSET - STANCE) * math.exp(-OMEGA * time_left)


def _problem(**kw) -> StepTimingProblem:
    base = dict(
        omega=OMEGA,
        dcm=_nominal_dcm(),
        zmp=STANCE,
        landing_nominal=LANDING,
        offset_nominal=OFFSET,
        time_left_nominal=T_NOM,
        landing_lower=LANDING - REACH,
        landing_upper=LANDING + REACH,
        time_left_min=0.05,
        time_left_max=1.5,
        swing_foot=np.array([0.3, -0.05]),
    )
    base.update(kw)
    return StepTimingProblem(**base)


def _assert_dynamics(problem, sol):
    """u + b = p + (xi - p) tau: the DCM at touch-down is where the LIPM takes it."""
    end = problem.zmp + (problem.dcm - problem.zmp) * sol.tau
    np.testing.assert_allclose(sol.landing + sol.offset, end, atol=SOLVER_TOL)
    assert sol.time_left == pytest.approx(math.log(sol.tau) / OMEGA, abs=1e-12)


def _closed_form(problem, weights):
    """min sum w_i (x_i - n_i)^2 s.t. A x = c, bounds inactive: x = n + W^-1 A' (A W^-1 A')^-1 (c - A n)."""
    tau_nom = math.exp(OMEGA * problem.time_left_nominal)
    rel = problem.dcm - problem.zmp
    n = np.array([*problem.landing_nominal, tau_nom, *problem.offset_nominal])
    w = np.array(
        [weights.landing, weights.landing, weights.timing / tau_nom**2]
        + [weights.offset, weights.offset]
    )
    a = np.array([[1.0, 0.0, -rel[0], 1.0, 0.0], [0.0, 1.0, -rel[1], 0.0, 1.0]])
    wi = np.diag(1.0 / w)
    lam = np.linalg.solve(a @ wi @ a.T, problem.zmp - a @ n)
    return n + wi @ a.T @ lam


def test_without_a_disturbance_the_answer_is_the_nominal_step():
    problem = _problem()
    sol = solve_step_timing(problem, WEIGHTS)
    np.testing.assert_allclose(sol.landing, LANDING, atol=SOLVER_TOL)
    np.testing.assert_allclose(sol.offset, OFFSET, atol=SOLVER_TOL)
    assert sol.time_left == pytest.approx(T_NOM, abs=SOLVER_TOL)
    _assert_dynamics(problem, sol)


def test_with_the_timing_held_the_landing_takes_the_offset_weights_share_of_the_deviation():
    """tau fixed: u + b = xi_end splits the deviation d as u - u_nom = d w_b / (w_u + w_b)."""
    dcm = _nominal_dcm() + np.array([0.01, -0.004])
    problem = _problem(dcm=dcm, time_left_min=T_NOM, time_left_max=T_NOM)
    sol = solve_step_timing(problem, WEIGHTS)
    end = STANCE + (dcm - STANCE) * math.exp(OMEGA * T_NOM)
    d = end - (LANDING + OFFSET)
    share = WEIGHTS.offset / (WEIGHTS.landing + WEIGHTS.offset)
    np.testing.assert_allclose(sol.landing, LANDING + share * d, atol=SOLVER_TOL)
    np.testing.assert_allclose(sol.offset, OFFSET + (1 - share) * d, atol=SOLVER_TOL)
    assert sol.time_left == pytest.approx(T_NOM, abs=1e-12)


@pytest.mark.parametrize("error", [[0.01, 0.0], [-0.008, 0.006], [0.004, -0.01]])
def test_with_the_bounds_inactive_it_is_the_closed_form_of_the_equality_constrained_qp(error):
    problem = _problem(dcm=_nominal_dcm() + np.array(error))
    sol = solve_step_timing(problem, WEIGHTS)
    x = _closed_form(problem, WEIGHTS)
    # the bounds are indeed inactive there
    assert np.all(np.abs(x[:2] - LANDING) < REACH) and 0.05 < math.log(x[2]) / OMEGA < 1.5
    np.testing.assert_allclose(sol.landing, x[:2], atol=SOLVER_TOL)
    assert sol.tau == pytest.approx(x[2], abs=SOLVER_TOL)
    np.testing.assert_allclose(sol.offset, x[3:], atol=SOLVER_TOL)
    assert sol.time_left != pytest.approx(T_NOM, abs=1e-3)  # the timing did take a share
    _assert_dynamics(problem, sol)


def test_a_deviation_within_the_margin_changes_nothing_but_the_offset():
    dcm = _nominal_dcm() + np.array([0.004, -0.003]) * math.exp(-OMEGA * T_NOM)
    problem = _problem(dcm=dcm, margin=0.005)
    sol = solve_step_timing(problem, WEIGHTS)
    np.testing.assert_allclose(sol.landing, LANDING, atol=1e-6)
    assert sol.time_left == pytest.approx(T_NOM, abs=1e-6)
    np.testing.assert_allclose(sol.offset, OFFSET + [0.004, -0.003], atol=1e-6)


def test_beyond_the_margin_only_the_excess_is_shared():
    """With the timing held, what exceeds the margin splits as without one."""
    d = np.array([0.03, -0.02])
    dcm = _nominal_dcm() + d * math.exp(-OMEGA * T_NOM)
    margin = 0.01
    problem = _problem(dcm=dcm, margin=margin, time_left_min=T_NOM, time_left_max=T_NOM)
    sol = solve_step_timing(problem, WEIGHTS)
    excess = d - np.sign(d) * margin
    share = WEIGHTS.offset / (WEIGHTS.landing + WEIGHTS.offset)
    np.testing.assert_allclose(sol.landing, LANDING + share * excess, atol=1e-6)


def test_a_forward_push_beyond_a_short_reach_lands_on_its_bound_and_shortens_the_step():
    reach = np.array([0.02, 0.02])
    problem = _problem(
        dcm=_nominal_dcm() + np.array([0.02, 0.0]),
        landing_lower=LANDING - reach,
        landing_upper=LANDING + reach,
    )
    free = solve_step_timing(replace(problem, landing_upper=LANDING + REACH), WEIGHTS)
    assert free.landing[0] > LANDING[0] + reach[0]  # the bound is in the way
    sol = solve_step_timing(problem, WEIGHTS)
    assert sol.landing[0] == pytest.approx(LANDING[0] + reach[0], abs=SOLVER_TOL)
    assert problem.time_left_min + 0.05 < sol.time_left < free.time_left < T_NOM - 0.02
    _assert_dynamics(problem, sol)


def test_a_push_beyond_reach_and_timing_ends_on_the_shortest_swing():
    tight = np.array([0.01, 0.01])
    problem = _problem(
        dcm=_nominal_dcm() + np.array([0.3, 0.0]),
        landing_lower=LANDING - tight,
        landing_upper=LANDING + tight,
        time_left_min=0.2,
    )
    sol = solve_step_timing(problem, WEIGHTS)
    assert sol.time_left == pytest.approx(0.2, abs=SOLVER_TOL)
    assert sol.landing[0] == pytest.approx(LANDING[0] + tight[0], abs=SOLVER_TOL)
    _assert_dynamics(problem, sol)


def test_the_swing_speed_bound_holds_and_binds():
    """A slow swing foot cannot reach the far landing: it lands nearer, along the chord of T."""
    problem = _problem(dcm=_nominal_dcm() + np.array([0.05, 0.0]), max_speed=0.3)
    free = solve_step_timing(replace(problem, max_speed=math.inf), WEIGHTS)
    sol = solve_step_timing(problem, WEIGHTS)
    travel = 0.3 * problem.travel_fraction * problem.chord_time(sol.tau)
    # the speed is bounded along x, y and the diagonals (an octagon)
    h = math.sqrt(0.5)
    octagon = np.array([[1.0, 0.0], [0.0, 1.0], [h, h], [h, -h]])
    reach = np.max(np.abs(octagon @ (sol.landing - problem.swing_foot)))
    assert reach == pytest.approx(travel, abs=SOLVER_TOL)  # on the bound
    free_reach = np.max(np.abs(octagon @ (free.landing - problem.swing_foot)))
    assert free_reach > 0.3 * problem.travel_fraction * free.time_left  # it did bind
    _assert_dynamics(problem, sol)


def test_the_speed_the_current_plan_asks_is_always_allowed():
    far = LANDING + np.array([0.09, 0.0])
    problem = _problem(
        dcm=_nominal_dcm(),
        max_speed=0.01,
        current_landing=far,
        current_time_left=T_NOM,
        landing_lower=far - 0.001,
        landing_upper=far + 0.001,
    )
    assert solve_step_timing(problem, WEIGHTS) is not None
    assert solve_step_timing(replace(problem, current_landing=None), WEIGHTS) is None


def test_the_interpolant_of_t_lies_below_t_within_omega_spacing_squared_over_8():
    problem = _problem(time_left_min=0.05, time_left_max=1.95)
    times = np.linspace(0.05, 1.95, 381)
    chord = np.array([problem.chord_time(t) for t in np.exp(OMEGA * times)])
    assert np.all(chord <= times + 1e-12)
    assert np.max(times - chord) <= OMEGA * CHORD_SPACING**2 / 8
    knots = np.linspace(0.05, 1.95, 20)  # 0.1 s apart: there it is exact
    np.testing.assert_allclose([problem.chord_time(t) for t in np.exp(OMEGA * knots)], knots)


# -- closed loop on the reduced model ---------------------------------------------------------
TIMING = ["step_adjustment.enabled=true", "step_adjustment.timing=true"]
PUSH_N = 1300.0  # forward at t = 2.5 s: above the step-adjustment record (1032 N on lipm)
MAX_FOOT_STEP = 0.02  # [m] the swing foot reference moves less than this in one 5 ms tick


def _run(sets, scenario="ten_steps"):
    import walker

    return walker.run(walker.load_scenario(scenario, sets), backend="lipm")


def _pushed(force_n):
    return [f"pushes.0.force=[{force_n!r}, 0.0, 0.0]", "pushes.0.time=2.5"]


@pytest.mark.parametrize(
    ("scenario", "sets"), [("ten_steps", []), ("circle", ["gait.steps=7"])]
)  # circle: the feet turn, 18 degrees a step
def test_with_timing_on_and_no_push_the_walk_is_the_nominal_one_to_the_bit(scenario, sets):
    off = _run([*TIMING[:1], *sets], scenario)
    on = _run([*TIMING, *sets], scenario)
    assert on.log["retimings"].shape == (0, 3) and on.summary["step_adjustments"]["count"] == 0
    assert set(on.log) - set(off.log) == {"retimings"}
    for key, value in off.log.items():
        np.testing.assert_array_equal(on.log[key], value, err_msg=key)


def test_a_forward_push_shortens_the_step_the_plan_follows_and_the_robot_survives():
    step_only = _run([*TIMING[:1], *_pushed(PUSH_N)])
    assert step_only.fell  # step adjustment alone cannot catch it
    # the leg reaches 0.3 m ahead of the stance foot, as far as step adjustment's box: more than
    # a longer step, the push needs a quicker one
    r = _run([*TIMING, *_pushed(PUSH_N), "step_adjustment.reach=[0.3, 0.3, 0.3]"])
    assert r.status == "ok"
    landed = r.log["landing_times"]
    assert landed.size == 10 and landed[1] < 3.0 - 0.1  # step 2 touched down well before 3 s
    retimed = r.log["retimings"]
    assert 2 in retimed[:, 1] and np.all(retimed[:, 0] >= 2.5)
    # each touch-down is where the last re-timing of its step put it
    for step in np.unique(retimed[:, 1]).astype(int):
        last = retimed[retimed[:, 1] == step][-1]
        assert landed[step - 1] == pytest.approx(last[2], abs=1e-9)
    # the later steps keep their nominal length, and the walk ends that much earlier
    after = int(retimed[-1, 1])
    np.testing.assert_allclose(np.diff(landed[after - 1 :]), 1.0, atol=1e-9)
    assert r.summary["sim_time_s"] == pytest.approx(15.0 - (11.0 - landed[-1]), abs=1e-9)
    # the swing foot and the phases follow the new timing: no jump in the foot reference, the
    # phase advances at each touch-down
    for foot in ("left_foot", "right_foot"):
        assert np.max(np.abs(np.diff(r.log[foot], axis=0))) < MAX_FOOT_STEP
    ticks = np.flatnonzero(np.diff(r.log["phase"])) + 1
    np.testing.assert_allclose(r.log["time"][ticks][1:11], landed, atol=1e-9)


# -- two-step lookahead ---------------------------------------------------------------------------
NEXT_LANDING = np.array([0.6, 0.05])  # u2_nom: the left foot's next landing
NEXT_REACH = np.array([0.1, 0.1])
# b_nom of the periodic 1 s walk without double support through STANCE, LANDING, NEXT_LANDING
# (0.2 m steps, feet 0.1 m apart): b_x = L / (e - 1), b_y = W / (e + 1), e = exp(omega 1 s)
_E = math.exp(OMEGA * 1.0)
PERIODIC = np.array([0.2 / (_E - 1.0), 0.1 / (_E + 1.0)])
ANKLE_REACH = 0.0475 - 0.01  # half the 9.5 cm sole, less the 1 cm support margin [m]
NEXT_PERIODIC = PERIODIC * [1.0, -1.0]  # the left foot's: the DCM inward of it is to its right


def _two_step(dy=0.0, **kw) -> StepTimingProblem:
    """The periodic walk's step with a next step, the DCM now moved by dy to the left."""
    dcm = STANCE + (LANDING + PERIODIC - STANCE) * math.exp(-OMEGA * T_NOM) + np.array([0.0, dy])
    base = dict(dcm=dcm, offset_nominal=PERIODIC, next_step=_next(shortest=0.2))
    base.update(kw)
    return _problem(**base)


def _next(**kw) -> NextStep:
    base = dict(
        landing_nominal=NEXT_LANDING,
        lower=-NEXT_REACH,
        upper=NEXT_REACH,
        double_support=0.0,  # a 1 s step without double support, as b_nom's 9 mm ahead makes it
        single_support=1.0,
    )
    base.update(kw)
    return NextStep(**base)


@pytest.mark.parametrize("double_support", [0.0, 0.2, 0.4])
def test_the_next_steps_dcm_map_is_the_integral_of_the_lipm_through_its_ramp_and_single_support(
    double_support,
):
    """xi' = omega (xi - zmp(t)), the ZMP ramping from p to u over D then held on u, integrated
    with a fine RK4 against the closed form c_u u + c_tau xi_td + c_p p."""
    nxt = _next(double_support=double_support)
    p, u, xi = np.array([0.2, 0.05]), np.array([0.4, -0.05]), np.array([0.43, 0.01])
    d, s = double_support, 0.8
    nxt = replace(nxt, single_support=s)
    c_u, c_tau, c_p = nxt.dcm_map(OMEGA, s)
    assert c_u + c_tau + c_p == pytest.approx(1.0, abs=1e-12)  # a shift moves everything

    def zmp(t):
        return p + (u - p) * min(t / d, 1.0) if d > 0 else u

    def f(t, x):
        return OMEGA * (x - zmp(t))

    x = xi.copy()
    for t0, length in ((0.0, d), (d, s)):  # each piece on its own: the ZMP has a kink at D
        steps = 2000
        h = length / steps
        for k in range(steps):
            t = t0 + k * h
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(c_u * u + c_tau * xi + c_p * p, x, atol=1e-9)


def test_with_a_next_step_and_no_disturbance_both_steps_are_the_nominal_ones():
    problem = _two_step()
    sol = solve_step_timing(problem, WEIGHTS)
    np.testing.assert_allclose(sol.next_offset, NEXT_PERIODIC, atol=1e-9)  # the model's b2_nom
    np.testing.assert_allclose(sol.landing, LANDING, atol=SOLVER_TOL)
    np.testing.assert_allclose(sol.next_landing, NEXT_LANDING, atol=SOLVER_TOL)
    assert sol.time_left == pytest.approx(T_NOM, abs=SOLVER_TOL)
    _assert_dynamics(problem, sol)


def test_the_next_steps_offset_is_where_the_dcm_map_takes_the_chosen_step():
    problem = _two_step(dcm=_nominal_dcm() + np.array([0.02, -0.01]), next_step=_next())
    sol = solve_step_timing(problem, WEIGHTS)
    c_u, c_tau, c_p = problem.next_step.dcm_map(OMEGA, 1.0)
    xi2 = c_u * sol.landing + c_tau * sol.dcm_end + c_p * problem.zmp
    np.testing.assert_allclose(sol.next_landing + sol.next_offset, xi2, atol=1e-6)
    _assert_dynamics(problem, sol)


def test_pushed_toward_the_stance_side_the_next_step_catches_the_dcm_the_swing_foot_cannot():
    """Standing on the left foot, the DCM pushed 2 cm to the left: with the ZMP held on the
    stance foot it leaves the foot's centre outward, and the right foot may not cross (its
    landing is held at the separation). Capture over two steps: the left foot's next step is
    planned quick and out beyond where the later steps move with this one, and it ends with the
    DCM over that foot's sole, where its ankle can hold it. The one-step answer plans
    nothing after its own touch-down: continued by a nominal-length next step, its DCM ends
    metres away."""
    separation = STANCE[1] - 0.09  # the right foot's centre at most here
    lower = LANDING - REACH
    upper = np.array([LANDING[0] + REACH[0], separation])
    two = _two_step(0.02, landing_lower=lower, landing_upper=upper, time_left_min=0.2, margin=0.01)
    sol = solve_step_timing(two, WEIGHTS)
    assert sol.landing[1] == pytest.approx(separation, abs=SOLVER_TOL)
    assert sol.next_single_support == 0.2
    moved = sol.landing - LANDING  # the later steps move with this one; the next one goes further
    assert sol.next_landing[1] > NEXT_LANDING[1] + moved[1] + 0.02
    assert abs(sol.next_offset[1]) < ANKLE_REACH  # caught sideways: over the next foot's sole
    _assert_dynamics(two, sol)
    one = solve_step_timing(replace(two, next_step=None), WEIGHTS)
    c_u, c_tau, c_p = two.next_step.dcm_map(OMEGA, 1.0)
    assert (c_u * one.landing + c_tau * one.dcm_end + c_p * STANCE)[1] > 1.0


def test_the_next_step_never_crosses_the_foot_that_lands_now():
    """Its bounds, set by the caller, hold: pushed toward the right while the right foot
    swings, the left (next) foot is kept at its bound however much it would like to follow."""
    pushed = _nominal_dcm() + np.array([0.0, -0.05])
    upper_y = -0.01  # d2_y at most this: the left foot stays 0.09 m off the right one
    nxt = _next(lower=np.array([-0.1, -0.2]), upper=np.array([0.1, upper_y]), shortest=0.2)
    sol = solve_step_timing(_problem(dcm=pushed, next_step=nxt), WEIGHTS)
    moved = sol.landing - LANDING
    assert sol.next_landing[1] - (NEXT_LANDING[1] + moved[1]) <= upper_y + SOLVER_TOL


def test_the_next_swing_keeps_to_the_speed_bound_over_the_single_support_it_assumes():
    """The stance-side push above: without a bound on the next swing the plan is a 0.2 s next
    step of 0.3 m that no swing foot makes; with it the next foot's mean speed from the stance
    foot stays within max_speed over travel_fraction of the single support the answer assumed."""
    separation = STANCE[1] - 0.09
    upper = np.array([LANDING[0] + REACH[0], separation])
    speed = 1.0
    free = _two_step(0.02, landing_upper=upper, time_left_min=0.2, margin=0.01, max_speed=speed)
    bound = replace(free, next_step=_next(shortest=0.2, swing_from=STANCE))
    a, b = solve_step_timing(free, WEIGHTS), solve_step_timing(bound, WEIGHTS)
    h = math.sqrt(0.5)
    octagon = np.array([[1.0, 0.0], [0.0, 1.0], [h, h], [h, -h]])

    def travel(s):
        return float(np.max(np.abs(octagon @ (s.next_landing - STANCE))))

    allowed = speed * bound.travel_fraction
    assert travel(a) > allowed * a.next_single_support + 0.05  # it would bind
    assert travel(b) <= allowed * b.next_single_support + SOLVER_TOL
    _assert_dynamics(bound, b)


def _rotation(yaw: float) -> np.ndarray:
    return np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])


def _turned(problem: StepTimingProblem, yaw: float) -> StepTimingProblem:
    """The same problem with every point turned by ``yaw`` about the origin, and its reach
    boxes (given about ``reach_origin``, and the next step's) turned with it."""
    r = _rotation(yaw)
    points = (
        "dcm", "zmp", "landing_nominal", "offset_nominal", "swing_foot", "current_landing",
        "reach_origin",
    )  # fmt: skip
    turned = {k: r @ getattr(problem, k) for k in points if getattr(problem, k) is not None}
    nxt = problem.next_step
    if nxt is not None:
        swing_from = None if nxt.swing_from is None else r @ nxt.swing_from
        turned["next_step"] = replace(
            nxt, landing_nominal=r @ nxt.landing_nominal, swing_from=swing_from, yaw=nxt.yaw + yaw
        )
    return replace(problem, reach_yaw=problem.reach_yaw + yaw, **turned)


@pytest.mark.parametrize(
    ("yaw_deg", "max_speed"), [(90.0, 1.0), (30.0, math.inf), (-135.0, 1.0)]
)  # the speed bound's octagon is the same turned by a multiple of 45 degrees
def test_reach_boxes_in_the_feet_frames_turn_the_answer_with_the_walk(yaw_deg, max_speed):
    """The stance-side push of above, with both reach boxes binding (the right foot held at the
    separation, the next step out against its box): turned as a whole, the walk's answer is the
    unturned one turned, and the touch-down time is the same."""
    separation = 0.09
    reach = np.array([[-0.1, -0.3], [0.4, -separation]])  # about the stance foot: x, y; lo, hi
    flat = _two_step(
        0.03,
        landing_lower=reach[0],
        landing_upper=reach[1],
        reach_origin=STANCE,
        time_left_min=0.2,
        margin=0.01,
        max_speed=max_speed,
        next_step=_next(shortest=0.2, swing_from=STANCE, upper=np.array([0.1, 0.04])),
    )
    sol = solve_step_timing(flat, WEIGHTS)
    assert sol.landing[1] - STANCE[1] == pytest.approx(-separation, abs=SOLVER_TOL)  # binds
    moved = sol.landing - LANDING
    assert sol.next_landing[1] - NEXT_LANDING[1] - moved[1] == pytest.approx(0.04, abs=1e-6)
    yaw = math.radians(yaw_deg)
    r = _rotation(yaw)
    turned = solve_step_timing(_turned(flat, yaw), WEIGHTS)
    np.testing.assert_allclose(turned.landing, r @ sol.landing, atol=1e-6)
    np.testing.assert_allclose(turned.next_landing, r @ sol.next_landing, atol=1e-6)
    assert turned.time_left == pytest.approx(sol.time_left, abs=1e-6)
    assert turned.next_single_support == sol.next_single_support


def _in_reach(final, side, reach, separation, nominal):
    """Each landing about the foot it stands beside (the other foot's last landing), in that
    foot's frame (these walks do not turn): within ``reach`` = (back, forward, out) and at least
    ``separation`` to its own side, or where the nominal plan put it relative to that foot."""
    back, forward, out = reach
    feet = {1: np.array([0.0, 0.05]), -1: np.array([0.0, -0.05])}  # ten_steps' initial stance
    nominal_feet = dict(feet)
    for k, s in enumerate(side):
        s = int(s)
        rel = final[k] - feet[-s]
        nominal_rel = nominal[k] - nominal_feet[-s]
        lo = np.minimum([-back, separation], [nominal_rel[0], s * nominal_rel[1]])
        hi = np.maximum([forward, out], [nominal_rel[0], s * nominal_rel[1]])
        assert np.all(np.array([rel[0], s * rel[1]]) >= lo - 1e-9), (k, rel)
        assert np.all(np.array([rel[0], s * rel[1]]) <= hi + 1e-9), (k, rel)
        feet[s], nominal_feet[s] = final[k], nominal[k]


def test_pushed_early_toward_the_stance_side_the_walk_side_steps_within_the_legs_reach():
    """lipm, 600 N to the left 0.125 s into step 2 (standing on the left foot; 135 % of the
    fixed-footstep bound). The right foot cannot cross, so the left foot's next step must catch
    the DCM: it lands further out than step adjustment's box about its planned landing allows
    (``max_offset`` 0.1 m), within the reach about the right foot. With the reach narrowed to
    about that box (0.3 m ahead of the stance foot, 0.2 m out) the robot falls."""
    push = ["pushes.0.force=[0.0, 600.0, 0.0]", "pushes.0.time=2.125"]
    r = _run([*TIMING, *push])
    assert r.status == "ok"
    final, planned = r.log["footsteps_final"], r.log["footsteps_planned"]
    assert np.max(np.abs(final[:, 1] - planned[:, 1])) > 0.1 + 0.05  # beyond the old box
    import walker

    scenario = walker.load_scenario("ten_steps", [*TIMING, *push])
    sa = scenario.step_adjustment
    sides = scenario.footstep_plan().swing_side
    _in_reach(final, sides, sa.reach, sa.min_foot_separation, planned)
    assert _run([*TIMING, *push, "step_adjustment.reach=[0.0, 0.3, 0.2]"]).fell

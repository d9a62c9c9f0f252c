"""The walking controller's units alone: the estimator and touch-down detection."""

import numpy as np
import pytest

from walker.control.estimator import DcmEstimator
from walker.control.lipm import LipmModel, omega_for_height
from walker.control.lqg import make_kalman_filter
from walker.control.touchdown import TouchdownDetector

DT = 0.005


def test_the_estimator_is_filterpy_s_filter_bit_for_bit_through_its_steady_state():
    """The pair against two plain filterpy filters run with predict/update every tick: the same
    estimates to the bit, also once the covariances have converged and the estimator runs
    filterpy's steady-state calls instead."""
    model = LipmModel.create(omega_for_height(1.0), DT)
    start = np.array([0.02, -0.01])
    est = DcmEstimator(model, 0.002, 0.005, start, 0.01)
    plain = [make_kalman_filter(model, 0.002, 0.005, np.array([s, s]), 0.01) for s in start]
    rng = np.random.default_rng(3)
    u_prev = None
    for tick in range(800):
        com, dcm = rng.normal(0.0, 0.01, 2), rng.normal(0.0, 0.01, 2)
        x = est.update(com, dcm, u_prev)
        for i, kf in enumerate(plain):
            if u_prev is not None:
                kf.predict(u=np.array([[u_prev[i]]]))
            kf.update(np.array([[com[i]], [dcm[i]]]))
            assert x[i].tolist() == kf.x[:, 0].tolist(), (tick, i)
        u_prev = rng.normal(0.0, 0.02, 2)
    assert est.steady == [True, True]  # the steady-state calls were reached and agreed
    assert est._steady is not None  # and the planes' one-product steady state was checked


def _detector():
    # 100 N means landed; the window is the swing's last 20 ticks, of which the last 2 are on time
    return TouchdownDetector(load=100.0, window_ticks=20, on_time_ticks=2, dt=DT)


def _first_detection(detector, land_tick, force_trace, side=1):
    for tick, (left, right) in enumerate(force_trace):
        if detector.detect(tick, 3, land_tick - tick, side, np.array([left, right])):
            return tick
    return None


def test_a_swing_foot_loaded_inside_the_window_is_detected_at_its_first_loaded_tick():
    trace = [(0.0, 300.0)] * 50 + [(150.0, 150.0)] * 20  # the left foot loaded from tick 50
    detector = _detector()
    assert _first_detection(detector, 60, trace) == 50
    assert detector.touchdowns == [(pytest.approx(50 * DT), 3, pytest.approx(10 * DT))]


def test_a_load_before_the_window_on_time_or_below_the_threshold_is_no_touch_down():
    loaded = [(150.0, 150.0)] * 70
    assert _first_detection(_detector(), 100, loaded[:79]) is None  # all before the window
    # loaded from the start: found at the window's first tick, 20 ticks before the landing
    assert _first_detection(_detector(), 60, loaded) == 40
    on_time = [(0.0, 300.0)] * 59 + [(150.0, 150.0)] * 5  # loaded 1 tick before: on time
    assert _first_detection(_detector(), 60, on_time) is None
    light = [(0.0, 300.0)] * 45 + [(99.0, 201.0)] * 20
    assert _first_detection(_detector(), 60, light) is None
    # the right foot swinging: the left one's load is the stance foot's, not a touch-down
    assert _first_detection(_detector(), 60, [(300.0, 0.0)] * 60, side=-1) is None
    assert _first_detection(_detector(), 60, [(0.0, 300.0)] * 60, side=-1) == 40
    assert not TouchdownDetector(0.0, 20, 2, DT).enabled


def _ten_steps(*sets):
    from walker.control import WalkingController
    from walker.scenario import load_scenario

    return WalkingController(load_scenario("ten_steps", list(sets)))


def test_the_schedule_moves_every_later_phase_by_a_step_s_extra_ticks():
    from walker.control.schedule import PhaseSchedule

    ctrl = _ten_steps()
    schedule = PhaseSchedule(ctrl.planner, ctrl.footsteps, ctrl.schedule.land_row)
    before, n_before = list(schedule.starts_list), schedule.n_ticks
    land = schedule.land_tick(2)
    schedule.extra_ticks[1] = 7  # step 2's single support 7 ticks longer
    schedule.retime(ctrl.footsteps)
    assert schedule.starts_list[:3] == before[:3]
    assert schedule.starts_list[3:] == [s + 7 for s in before[3:]]
    assert schedule.land_tick(2) == land + 7 and schedule.n_ticks == n_before + 7
    tick = before[2] + 3
    assert schedule.phase(tick) == 2 and schedule.phase(before[3] + 6) == 2
    assert schedule.phase(before[3] + 7) == 3


def test_the_tracker_integrates_only_inside_the_support_and_feeds_forward_until_the_fade():
    ctrl = _ten_steps()
    tracker, c = ctrl.tracker, ctrl.scenario.controller
    err = np.array([[0.0, 0.01], [0.0, -0.02]])  # (plane, [COM, DCM])
    tracker.integrate(err, outside=True)
    np.testing.assert_array_equal(tracker.integral, [0.0, 0.0])  # no wind-up
    tracker.integrate(err, outside=False)
    np.testing.assert_array_equal(tracker.integral, c.control_dt * err[:, 1])
    u = tracker.feedback(err)
    assert np.all(np.sign(u) == np.sign(err[:, 1]))  # the ZMP moves toward the DCM error
    demand, expected = np.array([0.1, 0.0]), np.array([0.02, -0.01])
    small = np.zeros((2, 2))
    assert c.momentum_feedforward > 0.0
    np.testing.assert_allclose(
        tracker.feedforward(demand, expected, small), demand + c.momentum_feedforward * expected
    )
    beyond = np.array([[0.0, c.momentum_fade[1] + 0.01], [0.0, 0.0]])
    assert tracker.feedforward(demand, expected, beyond) is demand  # faded out: untouched
    assert tracker.feedforward(demand, None, small) is demand
    off = _ten_steps("controller.feedback=false").tracker
    np.testing.assert_array_equal(off.feedback(err), [0.0, 0.0])
    off.integrate(err, outside=False)
    np.testing.assert_array_equal(off.integral, [0.0, 0.0])


def test_the_controller_s_commands_are_the_dataclass_s_own_field_for_field():
    """``frozen_from`` (the dict as the instance's own) builds what ``Command(...)`` builds:
    every field, equal, and still frozen; so does the LIPM's ``measure`` a ``TrueState``."""
    import dataclasses

    import walker
    from walker.control.controller import Command, Measurement, WalkingController

    ctrl = WalkingController(walker.load_scenario("ten_steps"))
    cmd = ctrl.update(0, Measurement(np.zeros(2), np.zeros(2)))
    fields = {f.name: getattr(cmd, f.name) for f in dataclasses.fields(Command)}
    assert set(vars(cmd)) == set(fields)
    again = Command(**fields)
    for name, value in fields.items():
        np.testing.assert_array_equal(getattr(again, name), value, err_msg=name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cmd.tick = 1
    from walker.interfaces import TrueState
    from walker.sim import LipmBackend

    state = LipmBackend(walker.load_scenario("ten_steps")).measure()
    fields = {f.name: getattr(state, f.name) for f in dataclasses.fields(TrueState)}
    assert set(vars(state)) == set(fields)
    assert repr(TrueState(**fields)) == repr(state)


_EDGE_FLOATS = [0.0, -0.0, 1e-310, -1e-310, 0.1, -3.5, np.inf, -np.inf, np.nan, -np.nan]


def test_a_value_less_the_zero_offset_is_the_value_bit_for_bit():
    """Why the controller takes the ZMP itself as the CMP for ``NO_ZMP_OFFSET``: ``p - 0.0``
    is ``p`` to the bit (signed zeros, subnormals, infinities and NaNs too)."""
    from walker.control.controller import NO_ZMP_OFFSET

    values = np.array(_EDGE_FLOATS)
    for a in values:
        for b in values:
            p = np.array([a, b])
            assert (p - NO_ZMP_OFFSET).tobytes() == p.tobytes(), (a, b)


def test_the_controller_s_commands_are_the_same_with_no_offset_and_with_a_zero_one():
    """``NO_ZMP_OFFSET`` (no subtraction), ``None`` and a fresh ``np.zeros(2)`` (subtracted),
    with the measured ZMP as the filters' input: the same commands to the bit."""
    from walker.control import Measurement, WalkingController
    from walker.control.controller import NO_ZMP_OFFSET
    from walker.scenario import load_scenario

    scenario = load_scenario("ten_steps", ["gait.steps=2", "controller.kalman_input='measured'"])
    rng = np.random.default_rng(4)
    ticks = 300
    com, dcm, zmp = rng.normal(0.0, 0.01, (3, ticks, 2))
    runs = []
    for offset in (NO_ZMP_OFFSET, None, "zeros"):
        ctrl = WalkingController(scenario)
        commands = []
        for tick in range(ticks):
            o = np.zeros(2) if isinstance(offset, str) else offset
            m = Measurement(com=com[tick], dcm=dcm[tick], zmp=zmp[tick], zmp_offset=o)
            cmd = ctrl.update(tick, m)
            commands.append(
                {k: v.tobytes() for k, v in vars(cmd).items() if isinstance(v, np.ndarray)}
            )
        runs.append(commands)
    assert runs[0] == runs[1] == runs[2]


def test_the_estimator_s_plane_filter_is_make_kalman_filter_s_and_steps_as_filterpy_does():
    """Each plane's filter holds what ``make_kalman_filter``'s filterpy filter holds, to the
    bit, and its steady step is filterpy's predict_steadystate then update_steadystate."""
    from walker.control.estimator import _PlaneFilter

    model = LipmModel.create(omega_for_height(1.0), DT)
    start = np.array([0.02, -0.01])
    ours = _PlaneFilter(model, 0.002, 0.005, start, 0.01)
    theirs = make_kalman_filter(model, 0.002, 0.005, start, 0.01)
    for name in ("F", "B", "H", "Q", "R", "P", "x", "K", "_I"):
        a, b = getattr(ours, name), getattr(theirs, name)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert ours._alpha_sq == theirs._alpha_sq
    rng = np.random.default_rng(9)
    gain = rng.normal(0.0, 0.5, (2, 2))
    ours.K, theirs.K = gain.copy(), gain.copy()
    for _ in range(50):
        u, z = rng.normal(0.0, 0.05, (1, 1)), rng.normal(0.0, 0.05, (2, 1))
        ours.steady_step(u, z)
        theirs.predict_steadystate(u=u)
        theirs.update_steadystate(z)
        assert ours.x.tobytes() == theirs.x.tobytes()


def test_a_walk_does_not_load_filterpy():
    """The estimator runs its own steps: filterpy (and the scipy.stats its package imports,
    about 0.6 s) stays the tests' reference."""
    import subprocess
    import sys

    code = (
        "import sys, walker; walker.run(walker.load_scenario('ten_steps', ['gait.steps=1']), "
        "'lipm'); print('filterpy' in sys.modules, 'scipy.stats' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_a_phase_s_double_support_from_is_where_the_schedule_s_state_turns_double_support():
    """``PhaseSchedule.double_support_from`` (the compiled tick's walking state without a swing)
    against ``state`` at every tick of every phase of a walk."""
    from walker.walking_state import DOUBLE_SUPPORT, STANDING

    schedule = _ten_steps("gait.steps=3").schedule
    starts = schedule.starts_list
    for phase in range(len(starts)):
        end = starts[phase + 1] if phase + 1 < len(starts) else schedule.n_ticks
        for tick in range(starts[phase], end):
            want = schedule.state(tick, phase, 0)
            assert want in (DOUBLE_SUPPORT, STANDING)
            assert (want == DOUBLE_SUPPORT) == (tick >= schedule.double_support_from(phase))


def test_a_copy_of_the_tracker_keeps_its_buffers_views_of_its_own_state():
    import copy

    tracker = _ten_steps("gait.steps=2").tracker
    tracker.last_cmp, tracker.com_command = tracker.cmp_buffer, tracker.command_buffer
    tracker.state[:] = np.arange(8.0)
    twin = copy.deepcopy(tracker)
    assert not np.shares_memory(twin.state, tracker.state)
    for name in ("integral", "cmp_buffer", "command_buffer"):
        assert np.shares_memory(getattr(twin, name), twin.state), name
    assert twin.last_cmp is twin.cmp_buffer and twin.com_command is twin.command_buffer
    twin.state[:] = -1.0
    np.testing.assert_array_equal(twin.command_buffer, [[-1.0, -1.0], [-1.0, -1.0]])
    np.testing.assert_array_equal(tracker.integral, [0.0, 1.0])

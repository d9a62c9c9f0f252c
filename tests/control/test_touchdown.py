"""Early touch-down: a swing foot that carries load late in its swing ends the single support.

The controller is driven here by measurements of its own plan (the COM and DCM where the plan
puts them) and by foot forces written by hand, so that what it does with a touch-down is seen
against the plan's exact timing: the single support is cut to the ticks it has had, every later
phase starts that much earlier, and nothing else moves.
"""

import numpy as np
import pytest

from walker.control import GRAVITY, Measurement, WalkingController
from walker.errors import ScenarioError
from walker.planning import LEFT
from walker.scenario import load_scenario

THRESHOLD = 0.3  # of the robot's weight (not the default, to see that the field is read)
WINDOW = 0.1  # [s]
ON_TIME = 0.01  # [s]: 2 ticks (not the default either)


def _controller(*sets: str) -> WalkingController:
    s = load_scenario(
        "ten_steps",
        [
            f"controller.touchdown_force={THRESHOLD}",
            f"controller.touchdown_window={WINDOW}",
            f"controller.touchdown_on_time={ON_TIME}",
            *sets,
        ],
    )
    return WalkingController(s)


def _drive(ctrl: WalkingController, ticks: int, loads=None):
    """Run ``ticks`` control ticks on measurements of the current plan; ``loads(tick, ctrl)``
    gives the feet's vertical forces (left, right) [N]. Returns the commands."""
    commands = []
    for tick in range(ticks):
        row = ctrl.plan.row(tick)
        force = None if loads is None else np.asarray(loads(tick, ctrl), dtype=float)
        m = Measurement(ctrl.plan.com[row].copy(), ctrl.plan.dcm[row].copy(), foot_force=force)
        commands.append(ctrl.update(tick, m))
    return commands


def _weight(ctrl: WalkingController) -> float:
    return ctrl.scenario.robot.mass * GRAVITY


def _landing_tick(ctrl: WalkingController, step: int) -> int:
    """The planned touch-down tick of ``step`` under the controller's present timing."""
    g = ctrl.scenario.gait
    land_row = int(round(g.single_support_duration / ctrl.dt))
    return ctrl._starts_list[step] + land_row + int(ctrl._extra_ticks[step - 1])


def _swing_load(step: int, when: int, force: float):
    """The swing foot of ``step`` carries ``force`` from tick ``when`` on (the stance foot the
    rest of the weight)."""

    def loads(tick, ctrl):
        side = int(ctrl.footsteps.swing_side[step - 1])
        swing = force if tick >= when else 0.0
        rest = _weight(ctrl) - swing
        return (swing, rest) if side == LEFT else (rest, swing)

    return loads


@pytest.mark.parametrize("dsd", [0.0, 0.2])
def test_a_loaded_swing_foot_in_the_window_ends_the_single_support_at_that_tick(dsd):
    ctrl = _controller(f"gait.double_support_duration={dsd}")
    reference = _controller(f"gait.double_support_duration={dsd}")
    land = _landing_tick(ctrl, 1)
    early = 4  # ticks
    starts_before = list(ctrl._starts_list)
    commands = _drive(ctrl, land + 1, _swing_load(1, land - early, 1.5 * THRESHOLD * _weight(ctrl)))
    # the touch-down tick is the first of the double support (or, without one, of step 2)
    assert commands[land - early - 1].swing_side != 0
    assert commands[land - early].swing_side == 0 if dsd > 0 else commands[land - early].phase == 2
    assert ctrl.touchdowns == [pytest.approx(((land - early) * ctrl.dt, 1, early * ctrl.dt))]
    # step 1's single support lost exactly those ticks; every later phase starts that much earlier
    assert ctrl._extra_ticks.tolist() == [-early] + [0] * (ctrl.scenario.gait.steps - 1)
    np.testing.assert_array_equal(
        np.array(ctrl._starts_list[2:]), np.array(starts_before[2:]) - early
    )
    assert ctrl.n_ticks == reference.n_ticks - early
    # the double support keeps its planned duration
    assert ctrl._starts_list[2] - (land - early) == int(round(dsd / ctrl.dt))
    # the swing foot's target is its landing from the touch-down on
    side = int(ctrl.footsteps.swing_side[0])
    foot = commands[land - early].left_foot if side == LEFT else commands[land - early].right_foot
    np.testing.assert_allclose(foot[:2], ctrl.footsteps.landings[0], atol=1e-12)
    assert foot[2] == 0.0


def test_a_load_below_the_threshold_is_no_touch_down():
    ctrl, reference = _controller(), _controller()
    land = _landing_tick(ctrl, 1)
    _drive(ctrl, land + 2, _swing_load(1, land - 4, 0.99 * THRESHOLD * _weight(ctrl)))
    assert ctrl.touchdowns == []
    assert ctrl._starts_list == reference._starts_list


def test_a_landing_in_the_swing_s_last_on_time_ticks_is_on_time_and_one_tick_earlier_is_not():
    on_time = int(round(ON_TIME / 0.005))
    for early, detected in ((on_time, False), (on_time + 1, True)):
        ctrl, reference = _controller(), _controller()
        land = _landing_tick(ctrl, 1)
        _drive(ctrl, land + 2, _swing_load(1, land - early, 2.0 * THRESHOLD * _weight(ctrl)))
        if detected:
            assert [(k, round(e / ctrl.dt)) for _, k, e in ctrl.touchdowns] == [(1, early)]
        else:
            assert ctrl.touchdowns == []
            assert ctrl._starts_list == reference._starts_list


def test_an_on_time_margin_as_long_as_the_window_is_refused_while_detection_is_on():
    with pytest.raises(ScenarioError, match="controller.touchdown_on_time"):
        load_scenario("ten_steps", ["controller.touchdown_on_time=0.1"])
    s = load_scenario(
        "ten_steps", ["controller.touchdown_on_time=0.1", "controller.touchdown_force=0"]
    )
    assert s.controller.touchdown_force == 0.0


def test_a_load_before_the_window_is_a_scuff_not_a_touch_down():
    ctrl, reference = _controller(), _controller()
    land = _landing_tick(ctrl, 1)
    window_opens = land - int(round(WINDOW / ctrl.dt))
    heavy = _swing_load(1, window_opens - 10, 2.0 * THRESHOLD * _weight(ctrl))

    def loads(tick, c):  # loaded for the 10 ticks before the window, free again in it
        return heavy(tick, c) if tick < window_opens else _swing_load(1, land, 0.0)(tick, c)

    _drive(ctrl, land + 2, loads)
    assert ctrl.touchdowns == []
    assert ctrl._starts_list == reference._starts_list


def test_the_stance_foot_s_load_or_no_force_reading_changes_nothing():
    ctrl, blind = _controller(), _controller()
    ticks = _landing_tick(ctrl, 2) + 2

    def stance_only(tick, c):  # the swing foot unloaded, the stance foot the whole weight
        side = int(c.plan.swing_side[c.plan.row(tick)])
        w = _weight(c)
        return (0.0, w) if side == LEFT else (w, 0.0) if side else (0.5 * w, 0.5 * w)

    loaded = _drive(ctrl, ticks, stance_only)
    unmeasured = _drive(blind, ticks)  # a backend that measures no forces (a LIPM)
    assert ctrl.touchdowns == [] and blind.touchdowns == []
    for a, b in zip(loaded, unmeasured, strict=True):
        for name in ("zmp_desired", "com_desired", "left_foot", "right_foot"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_off_at_zero():
    ctrl = WalkingController(load_scenario("ten_steps", ["controller.touchdown_force=0"]))
    land = _landing_tick(ctrl, 1)
    _drive(ctrl, land + 1, _swing_load(1, land - 4, 300.0))
    assert ctrl.touchdowns == []


def test_each_step_is_cut_once_and_later_steps_keep_their_length():
    ctrl = _controller("gait.double_support_duration=0.1")
    early = {1: 3, 2: 5}  # ticks

    def loads(tick, c):  # each step's swing foot loaded from its early touch-down on
        w = _weight(c)
        phase = max(k for k in range(len(c._starts_list)) if c._starts_list[k] <= tick)
        if not 1 <= phase <= 2:
            return (0.5 * w, 0.5 * w)
        swing = 1.5 * THRESHOLD * w if tick >= _landing_tick(c, phase) - early[phase] else 0.0
        side = int(c.footsteps.swing_side[phase - 1])
        return (swing, w - swing) if side == LEFT else (w - swing, swing)

    _drive(ctrl, _landing_tick(ctrl, 3) - 30, loads)
    assert [(k, round(e / ctrl.dt)) for _, k, e in ctrl.touchdowns] == [(1, 3), (2, 5)]
    assert ctrl._extra_ticks[:3].tolist() == [-3, -5, 0]
    tpp = ctrl.planner.ticks_per_phase
    assert np.diff(ctrl._starts_list[:5]).tolist() == [tpp, tpp - 3, tpp - 5, tpp]

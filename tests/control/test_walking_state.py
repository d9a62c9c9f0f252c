"""The walking phases as explicit states (walker.walking_state) over whole walks."""

import itertools

import numpy as np
import pytest

import walker
from walker import walking_state as ws
from walker.control import Measurement, WalkingController
from walker.scenario import load_scenario


def _runs(states):
    """The sequence of states with repeats collapsed."""
    return [s for s, _ in itertools.groupby(int(x) for x in states)]


def _expected(swing_sides, double_support: bool):
    """Standing, (the first weight shift,) each step's stance (then its double support),
    standing."""
    stances = [ws.RIGHT_STANCE if side == 1 else ws.LEFT_STANCE for side in swing_sides]
    if not double_support:
        return [ws.STANDING, *stances, ws.STANDING]
    middle = [x for stance in stances for x in (stance, ws.DOUBLE_SUPPORT)]
    return [ws.STANDING, ws.DOUBLE_SUPPORT, *middle, ws.STANDING]


DS = ["gait.double_support_duration=0.2", "gait.step_duration=0.8"]


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("ten_steps", []),  # no double support
        ("ten_steps", ["gait.steps=3", *DS]),
        ("turn_in_place_90", []),
        ("step_adjust_push_120", ["gait.steps=5", "step_adjustment.timing=true"]),  # step timing on
    ],
)
def test_a_walk_stands_shifts_its_weight_alternates_its_stances_and_stands(name, sets):
    scenario = load_scenario(name, sets)
    result = walker.run(scenario, "lipm")
    log = result.log
    states = log["walking_state"]
    swing_sides = WalkingController(scenario).footsteps.swing_side.tolist()
    assert _runs(states) == _expected(swing_sides, scenario.gait.double_support_duration > 0)
    for a, b in itertools.pairwise(_runs(states)):
        assert b in ws.TRANSITIONS[a]
    # the stance the state names is the foot that does not swing, tick by tick
    np.testing.assert_array_equal(
        np.array(ws.SWING_SIDE)[states], np.where(log["swing_side"] != 0, log["swing_side"], 0)
    )
    # the first weight shift starts when the initial stand's hold (a single support's time) ends
    first_shift = int(np.argmax(states != ws.STANDING))
    hold = int(round(scenario.gait.single_support_duration / scenario.controller.control_dt))
    assert first_shift == hold
    # standing at the end from the final stand (phase steps + 1) on
    final = scenario.gait.steps + 1
    assert np.all(states[log["phase"] >= final] == ws.STANDING)
    assert np.all(states[(log["phase"] >= 1) & (log["phase"] < final)] != ws.STANDING)


def test_the_phase_state_of_each_kind_of_tick():
    assert ws.phase_state(0, 0, 0, 10, 4) == ws.STANDING
    assert ws.phase_state(0, 0, 9, 10, 4) == ws.STANDING
    assert ws.phase_state(0, 0, 10, 10, 4) == ws.DOUBLE_SUPPORT
    assert ws.phase_state(2, 1, 3, 10, 4) == ws.RIGHT_STANCE  # the left foot swings
    assert ws.phase_state(2, -1, 3, 10, 4) == ws.LEFT_STANCE
    assert ws.phase_state(4, 0, 12, 10, 4) == ws.DOUBLE_SUPPORT
    assert ws.phase_state(5, 0, 0, 10, 4) == ws.STANDING  # the final stand
    assert ws.phase_state(6, 0, 50, 10, 4) == ws.STANDING  # the standing tail
    for state in range(4):
        assert ws.STANCE_SIDE[state] == -ws.SWING_SIDE[state]
        assert ws.is_single_support(state) == (ws.SWING_SIDE[state] != 0)
        assert ws.from_swing_side(ws.SWING_SIDE[state]) in (state, ws.DOUBLE_SUPPORT)
    assert ws.from_swing_side(0, walking=False) == ws.STANDING


def test_no_state_is_its_own_transition_and_every_state_can_be_left():
    for state, after in ws.TRANSITIONS.items():
        assert state not in after and after


def test_a_command_made_without_a_state_takes_the_one_its_swing_side_implies():
    ctrl = WalkingController(load_scenario("ten_steps"))
    cmd = ctrl.update(0, Measurement(np.zeros(2), np.zeros(2)))
    assert cmd.walking_state == ws.STANDING
    fields = {k: getattr(cmd, k) for k in cmd.__dataclass_fields__} | {"walking_state": None}
    assert type(cmd)(**(fields | {"swing_side": 1})).walking_state == ws.RIGHT_STANCE
    assert type(cmd)(**(fields | {"swing_side": 0})).walking_state == ws.DOUBLE_SUPPORT


def test_the_walking_state_module_imports_nothing_from_walker():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(ws))
    names = [
        n.module if isinstance(n, ast.ImportFrom) else a.name
        for n in ast.walk(tree)
        if isinstance(n, ast.Import | ast.ImportFrom)
        for a in getattr(n, "names", [])
    ]
    assert not [n for n in names if n and n.startswith("walker")]

"""``WholeBodyIK.advance``, the preview's lean step, is ``track_arrays``'s step without its
bookkeeping: the same configurations bit for bit, the reach checked for a whole sequence at
once as ``track`` checks each row, and the momentum of two configurations as
``angular_momentum`` forms it."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest

from walker.errors import IKError
from walker.kinematics import IDENTITY_ROTATION
from walker.kinematics.ik import advance_rows
from walker.kinematics.whole_body import CommandKinematics
from walker.robot_model import load_robot_model

CONTROL_DT = 0.005  # [s]
TICKS = 60  # a swing's worth of targets at control rate, lifting and moving the left sole
SWING_SPEED = 0.5  # [m/s] forward, of the left sole
LIFT_M = 0.04


def _targets(tick: int, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = tick * CONTROL_DT
    left = np.array([SWING_SPEED * s, width, LIFT_M * np.sin(np.pi * tick / TICKS)])
    right = np.array([0.0, -width, 0.0])
    com = np.array([0.3 * SWING_SPEED * s, 0.5 * width])
    return com, left, right


def _configurations(kinematics: CommandKinematics) -> list[np.ndarray | None]:
    """The configurations of the last three tracks, earliest first (None: no track yet)."""
    return [None if track is None else track[0] for track in kinematics._tracks]


@pytest.fixture(scope="module")
def kinematics() -> CommandKinematics:
    kinematics = CommandKinematics(load_robot_model())
    kinematics.stance(np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0]))
    kinematics.reset()
    return kinematics


def test_advance_takes_tracks_steps_bit_for_bit(kinematics):
    tracked, lean = copy.deepcopy(kinematics), copy.deepcopy(kinematics)
    turned = np.array(
        [[np.cos(0.2), -np.sin(0.2), 0.0], [np.sin(0.2), np.cos(0.2), 0.0], [0.0, 0.0, 1.0]]
    )
    for tick in range(TICKS):
        com, left, right = _targets(tick, 0.1)
        rotation = turned if tick % 2 else IDENTITY_ROTATION  # both of the step's paths
        tracked.track(com, left, right, IDENTITY_ROTATION, rotation, IDENTITY_ROTATION)
        q = lean.advance(com, left, right, IDENTITY_ROTATION, rotation, IDENTITY_ROTATION)
        assert q.tobytes() == tracked.last.q.tobytes()
    assert lean.ik.last_solution.tobytes() == tracked.ik.last_solution.tobytes()


def test_advance_refuses_non_finite_targets_and_keeps_the_warm_start(kinematics):
    lean = copy.deepcopy(kinematics)
    before = lean.ik.last_solution
    com, left, right = _targets(0, 0.1)
    left[0] = np.nan
    with pytest.raises(IKError, match="not finite"):
        lean.advance(com, left, right, IDENTITY_ROTATION, IDENTITY_ROTATION, IDENTITY_ROTATION)
    assert lean.ik.last_solution.tobytes() == before.tobytes()


def test_first_out_of_reach_is_the_first_row_the_reach_check_refuses(kinematics):
    ik = kinematics.ik
    n = 50
    left = np.zeros((n, 3))
    right = np.zeros((n, 3))
    left[:, 1] = np.linspace(0.1, 4.0, n)  # soles further apart row by row, past the reach
    refused = []
    for k in range(n):
        try:
            ik.reach.check(left[k], IDENTITY_ROTATION, right[k], IDENTITY_ROTATION)
        except IKError:
            refused.append(k)
    assert 0 < refused[0] < n - 1
    assert ik.reach.first_out_of_reach(left, right) == refused[0]
    assert ik.reach.first_out_of_reach(left[: refused[0]], right[: refused[0]]) == -1


def test_momentum_between_two_tracks_is_angular_momentum_bit_for_bit(kinematics):
    tracked = copy.deepcopy(kinematics)
    for tick in range(3):
        tracked.track(*_targets(tick, 0.1))
    expected = tracked.angular_momentum(CONTROL_DT)
    got = tracked.momentum_between(*_configurations(tracked)[1:], CONTROL_DT)
    assert np.abs(expected).max() > 0.0
    assert np.array(got).tobytes() == expected.tobytes()


def test_plan_stepper_is_track_then_angular_momentum_bit_for_bit(kinematics):
    """The preview's row function: ``advance``'s configuration and the momentum since the row
    before, as ``track`` then ``angular_momentum`` form them (None at the first row)."""
    tracked, lean = copy.deepcopy(kinematics), copy.deepcopy(kinematics)
    row = lean.plan_stepper(CONTROL_DT)
    turned = np.array(
        [[np.cos(0.2), -np.sin(0.2), 0.0], [np.sin(0.2), np.cos(0.2), 0.0], [0.0, 0.0, 1.0]]
    )
    for tick in range(TICKS):
        com, left, right = _targets(tick, 0.1)
        rotation = turned if tick % 3 == 1 else IDENTITY_ROTATION
        tracked.track(com, left, right, IDENTITY_ROTATION, rotation, IDENTITY_ROTATION)
        got = row(com.tolist(), left, right, IDENTITY_ROTATION, rotation, IDENTITY_ROTATION)
        expected = tracked.angular_momentum(CONTROL_DT)
        if tick == 0:
            assert got is None and expected is None
        else:
            assert np.array(got).tobytes() == expected.tobytes()
    assert lean.ik.last_solution.tobytes() == tracked.ik.last_solution.tobytes()


def test_a_deep_copy_tracks_with_its_own_ik(kinematics):
    """``track`` calls the step it bound at construction: a deep copy's is its own IK's."""
    original = copy.deepcopy(kinematics)
    twin = copy.deepcopy(original)
    assert twin._step.__self__ is twin.ik._tracker
    assert original._step.__self__ is original.ik._tracker
    before = original.ik.last_solution
    twin.track(*_targets(1, 0.1))
    assert original.ik.last_solution.tobytes() == before.tobytes()
    assert twin.ik.last_solution.tobytes() != before.tobytes()


def _momentum_by_hand(kinematics, earlier, later, dt):
    """``angular_momentum`` from ``pin.difference`` of the two configurations, as formed
    without the IK's own velocity."""
    model = kinematics.ik.model
    v = pin.difference(model, earlier, later)
    v /= dt
    return pin.computeCentroidalMomentum(model, model.createData(), later, v).angular.copy()


def test_tracks_momentum_and_acceleration_with_the_steps_own_velocity_bit_for_bit(kinematics):
    """Once ``angular_momentum`` has run, each step forms the velocity of its pair of tracks
    (``track`` keeps it): the momentum and the acceleration are those of ``pin.difference``,
    through a reset, a refused target and a solve that moves the warm start."""
    tracked = copy.deepcopy(kinematics)
    seeded = 0
    for tick in range(TICKS):
        if tick == 20:
            tracked.reset()
        if tick == 30:
            com, left, right = _targets(tick, 0.1)
            left[0] = np.nan
            with pytest.raises(IKError):
                tracked.track(com, left, right)
        if tick == 40:
            tracked.ik.reset(tracked.ik.last_solution)  # a warm start the tracks did not leave
        tracked.track(*_targets(tick, 0.1))
        pair = tracked._velocities[0] if tracked._velocities else None
        seeded += pair is not None and pair[1] is _configurations(tracked)[2]
        got = tracked.angular_momentum(CONTROL_DT)
        if got is None:
            continue
        earlier, before, last = _configurations(tracked)
        expected = _momentum_by_hand(tracked, before, last, CONTROL_DT)
        assert got.tobytes() == expected.tobytes()
        acceleration = tracked.acceleration(CONTROL_DT)
        if acceleration is not None:
            model = tracked.ik.model
            v_before = pin.difference(model, earlier, before)
            v_before /= CONTROL_DT
            v_last = pin.difference(model, before, last)
            v_last /= CONTROL_DT
            expected = (v_last - v_before) / CONTROL_DT
            assert acceleration.tobytes() == expected.tobytes()
    assert seeded > TICKS // 2  # most pairs came from the steps themselves


def test_plan_momenta_are_the_plan_steppers_bit_for_bit(kinematics):
    """Upright rows: ``plan_momenta`` (``IKTracker.advance_rows``) yields ``plan_stepper``'s
    momenta and leaves its warm start, row by row."""
    stepped, lean = copy.deepcopy(kinematics), copy.deepcopy(kinematics)
    row = stepped.plan_stepper(CONTROL_DT)
    rows = [_targets(tick, 0.1) for tick in range(TICKS)]
    com_rows, left_rows, right_rows = (np.array([r[k] for r in rows]) for k in range(3))
    momenta = lean.plan_momenta(com_rows, left_rows, right_rows, CONTROL_DT)
    upright = IDENTITY_ROTATION
    for (com, left, right), got in zip(rows, momenta, strict=True):
        expected = row(com.tolist(), left, right, upright, upright, upright)
        assert (got is None) == (expected is None)
        if got is not None:
            assert np.array(got).tobytes() == np.array(expected).tobytes()
        assert lean.ik.last_solution.tobytes() == stepped.ik.last_solution.tobytes()


def test_advance_rows_refuses_a_non_finite_row_and_keeps_the_warm_start(kinematics):
    lean = copy.deepcopy(kinematics)
    rows = [_targets(tick, 0.1) for tick in range(3)]
    rows[2][1][0] = np.nan
    com = np.array([[r[0][0], r[0][1], lean.com_height] for r in rows])
    steps = advance_rows(
        lean.ik._tracker, com, np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
    )
    next(steps), next(steps)
    before = lean.ik.last_solution
    with pytest.raises(IKError, match="not finite"):
        next(steps)
    assert lean.ik.last_solution.tobytes() == before.tobytes()


def test_the_last_track_is_track_arrays_result(kinematics):
    """``last``, made when asked for, holds what ``track_arrays`` returns for the same step:
    its own copy of the configuration and the residual's floats."""
    tracked, arrays = copy.deepcopy(kinematics), copy.deepcopy(kinematics)
    assert tracked.last is None
    for tick in range(3):
        com, left, right = _targets(tick, 0.1)
        joints = tracked.track(com, left, right)
        target = np.array([com[0], com[1], arrays.com_height])
        upright = IDENTITY_ROTATION
        expected = arrays.ik.track_arrays(target, left, upright, right, upright, upright)
        last = tracked.last
        assert last is tracked.last  # made once a track
        assert joints.tobytes() == expected.joint_positions.tobytes()
        assert not np.shares_memory(last.q, tracked.ik._q_last)
        for name in ("q", "com_error_m", "foot_error_m", "foot_error_rad", "torso_error_rad"):
            assert (
                np.array(getattr(last, name)).tobytes()
                == np.array(getattr(expected, name)).tobytes()
            )
        assert tracked.converged == arrays.ik.accepts(expected)
    tracked.reset()
    assert tracked.last is None and not tracked.converged


def test_targets_written_in_place_are_read_anew_each_track(kinematics):
    """The step reads its targets where they are (the stabilizer writes the same arrays each
    tick): the same arrays written in place track as new arrays of the same values do, and a
    deep copy reads its own."""
    fresh, in_place = copy.deepcopy(kinematics), copy.deepcopy(kinematics)
    com, left, right = (np.zeros(2), np.zeros(3), np.zeros(3))
    torso = np.eye(3)
    for tick in range(TICKS):
        targets = _targets(tick, 0.1)
        turn = pin.exp3(np.array([0.0, 0.0, 0.002 * tick]))
        for array, values in zip((com, left, right, torso), (*targets, turn), strict=True):
            array[:] = values
        got = in_place.track(com, left, right, torso)
        expected = fresh.track(*(a.copy() for a in targets), np.ascontiguousarray(turn))
        assert got.tobytes() == expected.tobytes()
        if tick == TICKS // 2:  # a copy binds the arrays it is given itself
            in_place = copy.deepcopy(in_place)

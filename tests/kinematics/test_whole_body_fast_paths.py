"""The measured kinematics' fast paths give numpy's and Pinocchio's answers bit for bit."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest

from walker import load_scenario
from walker.fullbody import Stabilizer, StabilizerGains
from walker.kinematics import IDENTITY_ROTATION
from walker.kinematics.ik_kernels import symmetric_from_upper
from walker.kinematics.whole_body import CommandKinematics
from walker.linalg import least_norm
from walker.sim.mujoco_backend import MujocoRobot

SCENARIOS = {"biped": "ten_steps", "humanoid": "humanoid_ten_steps"}
CONFIGURATIONS = 10  # random measured configurations per robot
JOINT_SPREAD_RAD = 0.3  # about home
CONTROL_DT = 0.005  # [s]


def _bits(x: np.ndarray) -> np.ndarray:
    """The float64 array's bit patterns (so that -0.0 and 0.0 differ)."""
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def stabilizer(request) -> Stabilizer:
    robot = MujocoRobot(load_scenario(SCENARIOS[request.param]))
    return Stabilizer(
        robot.description, CommandKinematics(robot.robot_model), CONTROL_DT, StabilizerGains()
    )


def _measured(stabilizer: Stabilizer, rng: np.random.Generator):
    """The measured kinematics updated at random base poses and joint angles about home."""
    fk = stabilizer.fk
    home = stabilizer.kinematics.ik.home_configuration()
    for _ in range(CONFIGURATIONS):
        rotation = pin.exp3(rng.normal(scale=0.3, size=3))
        joints = home[7:] + rng.normal(scale=JOINT_SPREAD_RAD, size=home.size - 7)
        fk.update(home[:3] + rng.normal(scale=0.1, size=3), rotation, joints)
        yield fk


def _contact_inverse_dynamics_numpy(fk, acceleration, feet, wrenches) -> np.ndarray:
    """The contact inverse dynamics as the documented numpy expressions compute it."""
    model, data, q = fk._model, fk._data_dynamics, fk._q
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    gravity = pin.computeGeneralizedGravity(model, data, q)
    generalized = mass.dot(acceleration) + gravity
    if feet:
        stacked = np.vstack([fk.sole_jacobian(i) for i in feet])
        planned = np.concatenate(wrenches)
        residual = generalized[:6] - stacked[:, :6].T.dot(planned)
        correction = np.linalg.lstsq(stacked[:, :6].T, residual, rcond=None)[0]
        generalized = generalized - stacked.T.dot(planned + correction)
    return generalized[6:]


@pytest.mark.parametrize("compiled", (True, False))
def test_symmetric_from_upper_is_numpys_triu_sum_bit_for_bit(compiled):
    rng = np.random.default_rng(3)
    fn = symmetric_from_upper if compiled else symmetric_from_upper.py_func
    for n in (1, 6, 26):
        upper = rng.normal(size=(n, n))
        upper[rng.random((n, n)) < 0.3] = -0.0  # numpy's sum turns a -0.0 into 0.0
        for matrix in (upper, np.asfortranarray(upper)):
            out = np.full((n, n), np.nan)
            fn(out, matrix)
            expected = np.triu(matrix) + np.triu(matrix, 1).T
            assert np.array_equal(_bits(out), _bits(expected))


def test_least_norm_is_lstsq_bit_for_bit():
    rng = np.random.default_rng(5)
    for columns in (6, 12):
        rcond = np.finfo(np.float64).eps * columns
        for _ in range(50):
            a = rng.normal(size=(columns, 6)).T  # a transposed view, as the caller's
            b = rng.normal(size=6)
            expected = np.linalg.lstsq(a, b, rcond=None)[0]
            assert np.array_equal(_bits(least_norm(a, b, rcond)), _bits(expected))


@pytest.mark.filterwarnings("ignore:invalid value encountered in lstsq")
def test_least_norm_raises_as_lstsq_on_a_matrix_it_cannot_decompose():
    a = np.full((6, 12), np.nan)
    with pytest.raises(np.linalg.LinAlgError):
        least_norm(a, np.ones(6), np.finfo(np.float64).eps * 12)


@pytest.mark.parametrize("feet", ([], [0], [1], [0, 1]))
def test_contact_inverse_dynamics_is_the_numpy_expressions_bit_for_bit(stabilizer, feet):
    rng = np.random.default_rng(11)
    nv = stabilizer.fk._model.nv
    for fk in _measured(stabilizer, rng):
        acceleration = rng.normal(size=nv)
        wrenches = [rng.normal(scale=50.0, size=6) for _ in feet]
        expected = _contact_inverse_dynamics_numpy(fk, acceleration, feet, wrenches).copy()
        got = fk.contact_inverse_dynamics(acceleration, feet, wrenches)
        assert np.array_equal(_bits(got), _bits(expected))


def test_ankle_axes_are_the_joint_rotations_times_the_local_axes(stabilizer):
    rng = np.random.default_rng(13)
    for fk in _measured(stabilizer, rng):
        for foot in range(2):
            expected = np.array(
                [
                    fk._data.oMi[j].rotation.dot(axis)
                    for j, axis in zip(fk._joint_ids[foot], fk._axes_local[foot], strict=True)
                ]
            )
            assert np.array_equal(_bits(fk.ankle_axes(foot)), _bits(expected))


def test_the_axis_table_holds_the_ankle_axes_after_the_tick_s_other_kinematics(stabilizer):
    """Rows 3 to 5 of each ankle joint's velocity column are its world axis, bit for bit as
    ``ankle_axes`` forms it, also once the legs' gravity, inertia and sole Jacobians have run
    on the same data (as in a tick), and the measured placements are ``forwardKinematics``'."""
    rng = np.random.default_rng(19)
    fk = stabilizer.fk
    reference = fk._model.createData()
    for fk in _measured(stabilizer, rng):
        pin.forwardKinematics(fk._model, reference, fk._q)
        for j in range(fk._model.njoints):
            assert np.array_equal(
                _bits(reference.oMi[j].homogeneous), _bits(fk._data.oMi[j].homogeneous)
            )
        fk.gravity_and_inertia(rng.normal(size=fk._model.nv - 6))
        fk.gravity()
        fk.sole_jacobian(0), fk.sole_jacobian(1)
        table = fk.axis_table()
        assert table.shape == (6, fk._model.nv) and table.flags.f_contiguous
        for foot, columns in enumerate(fk.ankle_columns):
            assert np.array_equal(_bits(table[3:, columns].T), _bits(fk.ankle_axes(foot)))


def test_without_coordinate_axes_the_axis_table_is_filled_from_the_rotations(stabilizer):
    """An ankle axis that is not a coordinate axis of its joint's frame: the table is
    ``ankle_axes``' rotations times the local axes, and the update is ``forwardKinematics``."""
    twin = copy.deepcopy(stabilizer)
    twin.fk._axes_in_jacobian = False
    rng = np.random.default_rng(23)
    for fk in _measured(twin, rng):
        table = fk.axis_table()
        for foot, columns in enumerate(fk.ankle_columns):
            assert np.array_equal(_bits(table[3:, columns].T), _bits(fk.ankle_axes(foot)))


def test_a_copy_solves_on_its_own_buffers(stabilizer):
    rng = np.random.default_rng(17)
    fk = next(_measured(stabilizer, rng))
    twin = copy.deepcopy(fk)
    acceleration = rng.normal(size=fk._model.nv)
    wrench = [rng.normal(scale=50.0, size=6)]
    mine = fk.contact_inverse_dynamics(acceleration, [0], wrench).copy()
    theirs = twin.contact_inverse_dynamics(np.zeros_like(acceleration), [1], wrench)
    assert not np.shares_memory(theirs, fk.contact_inverse_dynamics(acceleration, [0], wrench))
    assert np.array_equal(
        _bits(fk.contact_inverse_dynamics(acceleration, [0], wrench)), _bits(mine)
    )


def test_acceleration_and_momentum_read_the_tracks_velocities(stabilizer):
    kinematics = copy.deepcopy(stabilizer.kinematics)
    kinematics.reset()
    ik, model = kinematics.ik, kinematics.ik.model
    home = ik.home_configuration()
    com = ik.center_of_mass(home)
    targets = ik.forward_kinematics(home)
    left, right = targets.left_foot_position, targets.right_foot_position
    for shift in (0.0, 0.002, 0.005, 0.009):
        kinematics.track(com + np.array([shift, 0.0, 0.0]), left, right)
        if kinematics._tracks[0] is None:
            continue
        earlier, before, last = (track[0] for track in kinematics._tracks)
        v_before = pin.difference(model, earlier, before) / CONTROL_DT
        v_last = pin.difference(model, before, last) / CONTROL_DT
        momentum = pin.computeCentroidalMomentum(model, model.createData(), last, v_last)
        assert np.array_equal(
            _bits(kinematics.angular_momentum(CONTROL_DT)), _bits(momentum.angular)
        )
        expected = (v_last - v_before) / CONTROL_DT
        assert np.array_equal(_bits(kinematics.acceleration(CONTROL_DT)), _bits(expected))


def test_soles_and_ankles_are_pinocchios_frame_placements(stabilizer):
    rng = np.random.default_rng(19)
    for fk in _measured(stabilizer, rng):
        for foot in range(2):
            position, rotation = fk.sole(foot)
            data = fk._model.createData()
            pin.forwardKinematics(fk._model, data, fk._q)
            sole = pin.updateFramePlacement(fk._model, data, fk._sole_ids[foot])
            ankle = pin.updateFramePlacement(fk._model, data, fk._ankle_ids[foot])
            assert np.array_equal(_bits(position), _bits(sole.translation))
            assert np.array_equal(_bits(rotation), _bits(sole.rotation))
            assert np.array_equal(_bits(fk.ankle(foot)), _bits(ankle.translation))


def test_placed_frames_are_views_of_pinocchios_placements_after_one_pass(stabilizer):
    rng = np.random.default_rng(23)
    for fk in _measured(stabilizer, rng):
        soles, ankles = fk.place_frames()
        data = fk._model.createData()
        pin.forwardKinematics(fk._model, data, fk._q)
        for foot in range(2):
            sole = pin.updateFramePlacement(fk._model, data, fk._sole_ids[foot])
            ankle = pin.updateFramePlacement(fk._model, data, fk._ankle_ids[foot])
            assert np.array_equal(_bits(soles[foot][0]), _bits(sole.translation))
            assert np.array_equal(_bits(soles[foot][1]), _bits(sole.rotation))
            assert np.array_equal(_bits(ankles[foot]), _bits(ankle.translation))
    twin = copy.deepcopy(fk)  # a copy's views show its own data
    twin.update(np.ones(3), np.eye(3), twin._q[7:] + 0.1)
    twin_soles, _ = twin.place_frames()
    assert not np.shares_memory(twin_soles[0][0], fk.place_frames()[0][0][0])


def test_a_copy_corrects_a_sole_on_its_own_buffers_as_the_original(stabilizer):
    """``sole_correction`` writes its normal matrix and step in buffers of its own: a deep
    copy's are the copy's (shared ones would let one correction overwrite the other's step)."""
    rng = np.random.default_rng(23)
    fk = next(_measured(stabilizer, rng))
    twin = copy.deepcopy(fk)
    leg = np.array(stabilizer.description.feet[0].leg_joints)
    joints = fk._q[7:].copy()
    target = fk.sole(0)[0] + np.array([0.01, -0.005, 0.02])
    mine = fk.sole_correction(0, joints, leg, target, IDENTITY_ROTATION, damping=0.1)
    theirs = twin.sole_correction(0, joints, leg, target, IDENTITY_ROTATION, damping=0.1)
    n = len(leg)
    assert not np.shares_memory(twin.correction._normals[n], fk.correction._normals[n])
    assert not np.shares_memory(twin.correction._steps[n], fk.correction._steps[n])
    assert not np.shares_memory(mine, fk.correction._steps[n])  # the caller's own copy
    assert np.abs(mine).max() > 0.0
    assert np.array_equal(_bits(mine), _bits(theirs))


@pytest.mark.parametrize("limited", [False, True])
def test_a_correction_into_out_is_the_one_returned_bit_for_bit(stabilizer, limited):
    """With ``out`` the step is written there (and returned), the same floats as the new array
    without it, also when a joint limit holds joints (the active set's rounds)."""
    rng = np.random.default_rng(29)
    leg = np.array(stabilizer.description.feet[1].leg_joints)
    held = 0  # corrections that held a joint
    for fk in _measured(stabilizer, rng):
        joints = fk._q[7:].copy()
        target = fk.sole(1)[0] + rng.normal(scale=0.03, size=3)
        limits = None
        if limited:  # bounds the step crosses on about half the joints
            lower, upper = joints[leg] - 1e-3, joints[leg] + 1e-3
            limits = (lower, upper)
        expected = fk.sole_correction(1, joints, leg, target, IDENTITY_ROTATION, limits=limits)
        out = np.full(len(leg), np.nan)
        got = fk.sole_correction(1, joints, leg, target, IDENTITY_ROTATION, limits=limits, out=out)
        assert got is out
        assert np.array_equal(_bits(out), _bits(expected))
        held += int(fk.correction._held[len(leg)].any())
    if limited:
        assert held > 0  # the active set's rounds ran


@pytest.mark.parametrize("limited", [False, True])
def test_a_bound_leg_correction_is_sole_correction_on_the_same_arguments_bit_for_bit(
    stabilizer, limited
):
    """``SoleCorrection.leg_correction`` (the leg, limits, offsets and step array held by
    ``bind_legs``) writes ``sole_correction``'s step, turned targets and held joints too (a
    step past a limit is ``sole_correction``'s own); a deep copy binds its own arrays."""
    rng = np.random.default_rng(31)
    legs = [np.array(f.leg_joints) for f in stabilizer.description.feet]
    n = len(legs[0])
    held = 0  # corrections that met a limit
    for measured in _measured(stabilizer, rng):
        fk = copy.deepcopy(measured)  # the fixture's stabilizer keeps its own binding
        joints = fk._q[7:].copy()
        q = joints + rng.normal(scale=0.01, size=joints.size)
        offsets = [rng.normal(scale=0.01, size=n) for _ in legs]
        steps = [np.full(n, np.nan) for _ in legs]
        spread = 1e-3 if limited else 10.0
        limits = [(q[leg] - spread, q[leg] + spread) for leg in legs]
        fk.correction.bind_legs(legs, limits, offsets, steps)
        twin = copy.deepcopy(fk)
        for foot, leg in enumerate(legs):
            target = fk.sole(foot)[0] + rng.normal(scale=0.03, size=3)
            rotation = IDENTITY_ROTATION if foot == 0 else pin.exp3(rng.normal(0, 0.1, 3))
            fk.correction.leg_correction(foot, joints, q, target, rotation)
            expected = fk.sole_correction(
                foot, joints, leg, target, rotation, limits=limits[foot],
                leg_joints=(q, offsets[foot]),
            )  # fmt: skip
            assert np.array_equal(_bits(steps[foot]), _bits(expected))
            held += int(fk.correction._held[n].any())
            mine = twin.correction._legs[3][foot]  # the copy's own step array
            twin.correction.leg_correction(foot, joints, q, target, rotation)
            assert not np.shares_memory(mine, steps[foot])
            assert np.array_equal(_bits(mine), _bits(expected))
    assert (held > 0) == limited


def test_the_bound_leg_calls_are_the_measured_kinematics_methods_bit_for_bit(stabilizer):
    """``leg_calls`` and ``frames_call`` (the stabilizer's per-tick Pinocchio calls, bound to
    their arguments) give ``gravity``, ``gravity_and_inertia``, ``sole_jacobian`` and
    ``place_frames``' floats; a copy's are on the copy's data."""
    rng = np.random.default_rng(37)
    for fk in _measured(stabilizer, rng):
        gravity, inertia, left, right = fk.leg_calls()
        place = fk.frames_call()
        acceleration = rng.normal(size=fk.joint_acceleration.size)
        expected = fk.gravity_and_inertia(acceleration).copy()
        fk.joint_acceleration[:] = acceleration
        assert np.array_equal(_bits(inertia()[6:]), _bits(expected))
        expected = fk.gravity().copy()
        assert np.array_equal(_bits(gravity()[6:]), _bits(expected))
        for foot, call in enumerate((left, right)):
            expected = fk.sole_jacobian(foot).copy()
            assert np.array_equal(_bits(call()), _bits(expected))
        ((sole, _), _), _ = fk.frame_views()
        before = sole.copy()
        sole[:] = np.nan  # placed again by the bound call
        place()
        assert np.array_equal(_bits(sole), _bits(before))
    twin = copy.deepcopy(fk)
    assert all(call.args[1] is twin._data for call in twin.leg_calls())
    assert twin.frames_call().args[1] is twin._data

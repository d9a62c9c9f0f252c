"""The IK's kernels give Pinocchio's and numpy's answers bit for bit, compiled or interpreted."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg.blas import dsyrk

from walker.errors import IKError
from walker.kinematics import IDENTITY_ROTATION, WholeBodyIK
from walker.kinematics.ik import YIELD_WEIGHT
from walker.kinematics.ik_kernels import (
    ADDRESSES,
    COM_TARGET,
    ERROR_AND_SYSTEM,
    ERROR_ONLY,
    GIVEN_SQUARED_AT,
    OUT_OF_REACH,
    POSTURE_DOT_ROWS,
    REACH,
    STEP,
    SYSTEM_ONLY,
    SYSTEM_STEP,
    bind_targets,
    clip_joints,
    correction_configuration,
    difference_into,
    hypot3,
    integrate_into,
    leg_limits_hit,
    log3_into,
    measured_configuration,
    sole_error,
    track_addresses,
    track_system,
    track_views,
)
from walker.kinematics.lapack import ROUTINES, fortran_ints, normal_solve_into
from walker.robot_model import load_robot_model

ROBOTS = ("biped", "humanoid")
CONFIGURATIONS = 20  # random configurations per robot
JOINT_SPREAD_RAD = 0.3  # about home
DAMPING = 1.234e-3  # a Levenberg-Marquardt damping with every bit of its mantissa in play


def _configurations(ik: WholeBodyIK, rng: np.random.Generator) -> list[np.ndarray]:
    out = []
    for _ in range(CONFIGURATIONS):
        q = ik.home_configuration()
        q[:3] += rng.normal(scale=0.1, size=3)
        q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.3, size=3))).coeffs()
        q[7:] += rng.normal(scale=JOINT_SPREAD_RAD, size=q.size - 7)
        out.append(q)
    return out


def _stacked_with_pinocchio(ik: WholeBodyIK, data, yielding: int) -> np.ndarray:
    """The stacked Jacobian's task rows as IKTracker built them with getFrameJacobian."""
    model, world = ik.model, pin.LOCAL_WORLD_ALIGNED
    jac = np.zeros((18, model.nv))
    jac[0:3] = data.Jcom
    jac[3:9] = pin.getFrameJacobian(model, data, ik._left_id, world)
    jac[9:15] = pin.getFrameJacobian(model, data, ik._right_id, world)
    jac[15:18] = pin.getFrameJacobian(model, data, ik._torso_id, world)[3:]
    if yielding >= 0:
        jac[3 + 6 * yielding : 9 + 6 * yielding] *= YIELD_WEIGHT
    return jac


def _tables(tracker) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """A copy of the tracker's tables (the posture rows of its Jacobian in place) and their
    views."""
    table, ints = tracker.table.copy(), tracker.ints.copy()
    return table, ints, track_views(table, ints)


def _addresses(tracker, com_now=None, left_now=None, right_now=None, rotations=None):
    """``track_system``'s address table on the tracker's Pinocchio arrays, or on the given ones
    in their place (in Pinocchio's layout: rotations Fortran-ordered), and on new Fortran
    scalars; with the arrays it points at, for the caller to keep while it calls."""
    views = tracker.views
    arrays = (
        views[0] if com_now is None else com_now,
        views[1] if left_now is None else left_now,
        views[3] if right_now is None else right_now,
        *((views[2], views[4], views[5]) if rotations is None else rotations),
        views[6], views[7], fortran_ints(), tracker.ik._joint_lower, tracker.ik._joint_upper,
    )  # fmt: skip
    return track_addresses(*arrays), arrays


def _call(fn, table, ints, addresses, targets, rotations, q, yielding, mode):
    """``fn`` (``track_system`` or its ``py_func``) on the given tables and address table, with
    ``targets`` (com, left, right) and ``rotations`` (left, right, torso, identity bits) bound
    in it (``bind_targets``) for the call."""
    _kept = bind_targets(addresses, 0, (*targets, *rotations[:3]))
    return fn(table, ints, addresses, q, rotations[3], yielding, mode)


def _system(fn, tracker, table, ints, targets, rotations, q, yielding, mode):
    """``_call`` on the tracker's Pinocchio arrays and the given tables."""
    addresses, _kept = _addresses(tracker)
    return _call(fn, table, ints, addresses, targets, rotations, q, yielding, mode)


UNREAD_ROTATIONS = (np.eye(3), np.eye(3), np.eye(3), 7)  # what a SYSTEM_ONLY call is given


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("yielding", (-1, 0, 1))
def test_track_system_jacobian_is_getframejacobian_bit_for_bit(robot, yielding):
    ik = WholeBodyIK(load_robot_model(robot))
    tracker = ik._tracker
    rng = np.random.default_rng(7)
    squared = 0.37
    for q in _configurations(ik, rng):
        tracker.kinematics(q)
        expected = _stacked_with_pinocchio(ik, tracker.data, yielding)
        error = rng.normal(size=tracker.error.size)
        weighted_expected = error.copy()
        if yielding >= 0:
            weighted_expected[3 + 6 * yielding : 9 + 6 * yielding] *= YIELD_WEIGHT
        nv = ik.model.nv
        views = tracker.views
        for fn in (track_system, track_system.py_func):
            table, ints, named = _tables(tracker)
            named["jacobian"][:18] = np.nan
            named["normal"][:] = np.nan
            named["error"][:] = error
            named["constants"][GIVEN_SQUARED_AT] = squared
            _system(fn, tracker, table, ints, (views[0], views[1], views[3]), UNREAD_ROTATIONS,
                    q, yielding, SYSTEM_ONLY)  # fmt: skip
            np.testing.assert_array_equal(named["jacobian"][:18], expected)
            np.testing.assert_array_equal(named["jacobian"][18:], tracker.jacobian[18:])
            np.testing.assert_array_equal(named["weighted_error"], weighted_expected)
            damping = ik.damping + ik.error_damping * squared
            np.testing.assert_array_equal(named["normal"], damping * np.eye(nv))


@pytest.mark.parametrize("robot", ROBOTS)
def test_dsyrk_onto_the_damping_is_the_damping_added_to_j_transpose_j_bit_for_bit(robot):
    """``track``'s normal equations: dsyrk with ``beta = 1`` on the kernel's damped identity
    gives the upper triangle of ``J^T J`` formed alone plus the damping on its diagonal."""
    ik = WholeBodyIK(load_robot_model(robot))
    tracker = ik._tracker
    nv = ik.model.nv
    rng = np.random.default_rng(11)
    for q in _configurations(ik, rng):
        tracker.kinematics(q)
        views = tracker.views
        table, ints, named = _tables(tracker)
        named["error"][:] = rng.normal(size=tracker.error.size)
        named["constants"][GIVEN_SQUARED_AT] = DAMPING
        _system(track_system, tracker, table, ints, (views[0], views[1], views[3]),
                UNREAD_ROTATIONS, q, -1, SYSTEM_ONLY)  # fmt: skip
        jac, normal = named["jacobian"], named["normal"]
        dsyrk(1.0, jac.T, beta=1.0, c=normal, overwrite_c=1)
        alone = dsyrk(1.0, jac.T)
        alone[np.diag_indices(nv)] += ik.damping + ik.error_damping * DAMPING
        upper = np.triu_indices(nv)
        np.testing.assert_array_equal(normal[upper], alone[upper])


@pytest.mark.parametrize("robot", ROBOTS)
def test_track_system_error_is_the_numpy_difference_log3_and_posture_rows(robot):
    ik = WholeBodyIK(load_robot_model(robot))
    tracker, rows = ik._tracker, ik._rows
    rng = np.random.default_rng(3)
    q = _configurations(ik, rng)[0]
    now, targets = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    rotations = [pin.exp3(rng.normal(scale=0.2, size=3)) for _ in range(3)]
    goals = [pin.exp3(rng.normal(scale=0.2, size=3)) for _ in range(3)]
    transposed = [np.asfortranarray(r) for r in rotations]  # Pinocchio's layout
    products = [g.dot(f.T) for g, f in zip(goals, transposed, strict=True)]  # as ik.py did
    for upright in range(8):
        expected = np.zeros(rows)
        expected[0:3], expected[3:6], expected[9:12] = targets - now
        for k, at in enumerate((6, 12, 15)):
            rotation = rotations[k].T if upright & (1 << k) else products[k]
            expected[at : at + 3] = pin.log3(rotation)
        posture = (ik._posture_home - q[ik._posture_q]) * ik._posture_weight
        expected[18:] = posture
        addresses, _kept = _addresses(tracker, now[0], now[1], now[2], transposed)
        for fn in (track_system, track_system.py_func):
            table, ints, named = _tables(tracker)
            norms = _call(fn, table, ints, addresses, targets, (*goals, upright), q, -1,
                          ERROR_ONLY)  # fmt: skip
            np.testing.assert_array_equal(named["error"], expected)
            c, lp, lr, rp, rr, t = (math.hypot(*block) for block in expected[:18].reshape(6, 3))
            squared = c * c + lp * lp + lr * lr + rp * rp + rr * rr + t * t
            if posture.size:
                squared += float(posture.dot(posture))
            assert tuple(norms) == (c, max(lp, rp), max(lr, rr), t, squared, 0, False)


@pytest.mark.parametrize("robot", ROBOTS)
def test_track_system_is_its_error_then_its_system(robot):
    """The fused call writes what an error-only call and a system-only call on its squared
    error write in turn; a non-finite error leaves the Jacobian and the normal matrix."""
    ik = WholeBodyIK(load_robot_model(robot))
    tracker = ik._tracker
    rng = np.random.default_rng(31)
    torso = pin.exp3(rng.normal(scale=0.2, size=3))
    rotations = (np.eye(3), np.eye(3), torso, 3)
    for n, q in enumerate(_configurations(ik, rng)[:4]):
        tracker.kinematics(q)
        views = tracker.views
        targets = tuple(views[k] + rng.normal(scale=0.01, size=3) for k in (0, 1, 3))
        if n == 3:
            targets[0][0] = np.nan
        yielding = n % 3 - 1
        table, ints, named = _tables(tracker)
        for name in ("jacobian", "normal"):
            named[name][:] = 7.0
        norms = _system(track_system, tracker, table, ints, targets, rotations, q, -1,
                        ERROR_ONLY)  # fmt: skip
        if np.isfinite(norms[4]):
            named["constants"][GIVEN_SQUARED_AT] = norms[4]
            _system(track_system, tracker, table, ints, targets, rotations, q, yielding,
                    SYSTEM_ONLY)  # fmt: skip
        for fn in (track_system, track_system.py_func):
            got_table, got_ints, _ = _tables(tracker)
            got_named = track_views(got_table, got_ints)
            for name in ("jacobian", "normal"):
                got_named[name][:] = 7.0
            got_named["constants"][:] = named["constants"]  # the given squared error, unread
            got = _system(fn, tracker, got_table, got_ints, targets, rotations, q, yielding,
                          ERROR_AND_SYSTEM)  # fmt: skip
            assert np.array_equal(np.float64(got), np.float64(norms), equal_nan=True)
            np.testing.assert_array_equal(got_table, table)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_step_on_a_system_only_call_is_the_fused_step_bit_for_bit(robot):
    """``_newton_step`` unfused (its own ``SYSTEM_ONLY`` call on the error and squared error a
    residual left, as for ``POSTURE_DOT_ROWS`` posture rows or more) takes the step the fused
    call's system takes."""
    ik = WholeBodyIK(load_robot_model(robot))
    tracker = ik._tracker
    rng = np.random.default_rng(37)
    for n, q in enumerate(_configurations(ik, rng)[:6]):
        tracker.kinematics(q)
        views = tracker.views
        targets = tuple(views[k] + rng.normal(scale=0.01, size=3) for k in (0, 1, 3))
        rotations = UNREAD_ROTATIONS  # upright: the identity bits, the arrays unread
        yielding = n % 3 - 1
        steps = []
        for mode in (STEP, ERROR_ONLY):
            got = _call(track_system, *tracker.head, targets, rotations, q, yielding, mode)
            steps.append(
                tracker._newton_step(q, got[4], yielding, got[5:] if mode == STEP else None)
            )
        np.testing.assert_array_equal(steps[0], steps[1])


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_step_call_is_its_system_then_normal_solve_and_integrate_bit_for_bit(robot):
    """``STEP`` writes what an ``ERROR_AND_SYSTEM`` call, ``normal_solve_into`` on its system and
    ``pin.integrate`` of its step then ``clip_joints`` write in turn (the step in ``rhs``, the
    Cholesky factor in ``normal``, the configuration in ``configuration``), compiled and
    interpreted; ``SYSTEM_STEP`` on the same squared error solves the same step."""
    ik = WholeBodyIK(load_robot_model(robot))
    tracker = ik._tracker
    rng = np.random.default_rng(41)
    rotations = (np.eye(3), np.eye(3), pin.exp3(rng.normal(scale=0.2, size=3)), 3)
    clipped_seen = set()
    for n, q in enumerate(_configurations(ik, rng)[:8]):
        if n % 2:  # joints at their limits: the step takes some past them
            q[7:] = ik._joint_lower
        tracker.kinematics(q)
        views = tracker.views
        targets = tuple(views[k] + rng.normal(scale=0.05, size=3) for k in (0, 1, 3))
        yielding = n % 3 - 1
        table, ints, named = _tables(tracker)
        norms = _system(track_system, tracker, table, ints, targets, rotations, q, yielding,
                        ERROR_AND_SYSTEM)  # fmt: skip
        info = normal_solve_into(named["jacobian"], named["weighted_error"], named["normal"],
                                 named["rhs"], ROUTINES, fortran_ints())  # fmt: skip
        assert info == 0
        named["configuration"][:] = pin.integrate(ik.model, q, named["rhs"])
        clipped = clip_joints(named["configuration"][7:], ik._joint_lower, ik._joint_upper)
        clipped_seen.add(clipped)
        for fn in (track_system, track_system.py_func):
            got_table, got_ints, got_named = _tables(tracker)
            got = _system(fn, tracker, got_table, got_ints, targets, rotations, q, yielding, STEP)
            assert got == (*norms[:5], 0, clipped)
            assert np.array_equal(got_table.view(np.int64), table.view(np.int64))
            got_table, got_ints, got_named = _tables(tracker)
            got_named["error"][:] = named["error"]
            got_named["constants"][GIVEN_SQUARED_AT] = norms[4]
            got = _system(fn, tracker, got_table, got_ints, targets, rotations, q, yielding,
                          SYSTEM_STEP)  # fmt: skip
            assert got == (0.0, 0.0, 0.0, 0.0, norms[4], 0, clipped)
            for name in ("rhs", "normal", "configuration"):
                np.testing.assert_array_equal(got_named[name], named[name])
    assert clipped_seen == {False, True}  # both of the step's ways


INTEGRATE_DRAWS = 50000  # random configurations and velocities per robot, compiled
INTEGRATE_DRAWS_INTERPRETED = 3000


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("interpreted", (False, True))
def test_integrate_into_is_pinocchio_integrate_bit_for_bit(robot, interpreted):
    """The free flyer's exp6 and quaternion product and the joints' sums, on velocities from
    1e-12 to 20 (both of exp6's and exp3's series branches, quaternions whose sign turns),
    zero angular velocity and zero velocity."""
    model = WholeBodyIK(load_robot_model(robot)).model
    fn = integrate_into.py_func if interpreted else integrate_into
    rng = np.random.default_rng(43)
    out = np.zeros(model.nq)
    for n in range(INTEGRATE_DRAWS_INTERPRETED if interpreted else INTEGRATE_DRAWS):
        q = pin.randomConfiguration(model) if n % 3 else pin.neutral(model)
        q[:3] = rng.normal(size=3)
        v = rng.normal(size=model.nv) * 10.0 ** rng.uniform(-12.0, 1.3)
        if n % 97 == 0:
            v[3:6] = 0.0
        if n % 89 == 0:
            v[:] = 0.0
        fn(q, v, out)
        assert out.tobytes() == pin.integrate(model, q, v).tobytes(), (q, v)


def test_track_addresses_refuses_an_array_laid_out_otherwise():
    tracker = WholeBodyIK(load_robot_model())._tracker
    with pytest.raises(ValueError, match="argument 3"):
        _addresses(tracker, rotations=(np.eye(3).T[:, ::-1], np.eye(3), np.eye(3)))
    with pytest.raises(ValueError, match="argument 0"):
        _addresses(tracker, com_now=np.zeros(4)[::2])


def test_bind_targets_points_at_each_target_or_a_contiguous_copy():
    addresses = np.zeros(ADDRESSES, dtype=np.int64)
    com, rows, turned = np.arange(3.0), np.zeros((4, 3)), np.eye(3).T[:, ::-1]
    kept = bind_targets(addresses, 0, (com, rows, np.arange(3)))
    assert kept[0] is com and kept[1] is rows and kept[2].dtype == np.float64
    kept += bind_targets(addresses, 5, (turned,))
    assert kept[3] is not turned and kept[3].flags.c_contiguous
    np.testing.assert_array_equal(kept[3], turned)
    for slot, array in zip((0, 1, 2, 5), kept, strict=True):
        assert addresses[COM_TARGET + slot] == array.__array_interface__["data"][0]
    with pytest.raises(ValueError, match="target 1 has shape"):
        bind_targets(addresses, 1, (np.zeros(4),))
    with pytest.raises(ValueError, match="target 3 has shape"):
        bind_targets(addresses, 3, (np.zeros(3),))


PRODUCT_SAMPLES = 20000  # random rotation pairs, compiled
PRODUCT_SAMPLES_INTERPRETED = 500


@pytest.mark.parametrize("interpreted", (False, True))
def test_rotation_product_is_numpy_dot_bit_for_bit(interpreted):
    """The error's product of a target rotation and a measured one's transpose (a C-ordered view
    of Pinocchio's Fortran-ordered matrix), left in ``products``, is ``np.dot``'s, as the IK's
    residual took it, and for general 3x3 matrices over many magnitudes."""
    fn = track_system.py_func if interpreted else track_system
    tracker = WholeBodyIK(load_robot_model())._tracker
    table, ints, named = _tables(tracker)
    views, q = tracker.views, tracker.ik.home_configuration()
    rng = np.random.default_rng(11)
    products = named["products"]
    now_fortran = np.zeros((3, 3), order="F")  # Pinocchio's layout
    addresses, _kept = _addresses(tracker, rotations=(now_fortran, views[4], views[5]))
    for n in range(PRODUCT_SAMPLES_INTERPRETED if interpreted else PRODUCT_SAMPLES):
        if n % 2:
            target, now = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
        else:
            target = rng.normal(size=(3, 3)) * 10.0 ** rng.integers(-8, 8, size=(3, 3))
            now = rng.normal(size=(3, 3)) * 10.0 ** rng.integers(-8, 8, size=(3, 3))
        now_fortran[:] = now
        now_t = now_fortran.T
        # the left sole's product alone (identity bits 2 and 4: the others upright)
        _call(fn, table, ints, addresses, (views[0], views[1], views[3]),
              (target, target, target, 6), q, -1, ERROR_ONLY)  # fmt: skip
        assert np.array_equal(products[0], np.dot(target, now_t)), (target, now)


@pytest.mark.parametrize("rows", range(1, POSTURE_DOT_ROWS))
def test_posture_rows_summed_in_order_are_numpy_dot(rows):
    """The sum ``track_system`` adds for the posture rows is ``np.dot`` of the rows with
    themselves below ``POSTURE_DOT_ROWS`` (the residual adds it in np.dot's place)."""
    rng = np.random.default_rng(rows)
    for _ in range(2000):
        values = rng.normal(size=rows) * 10.0 ** rng.integers(-6, 6, size=rows)
        total = 0.0
        for x in values.tolist():
            total += x * x
        assert total == float(values.dot(values))


HYPOT_SAMPLES = 20000  # random triples, compiled
HYPOT_SAMPLES_INTERPRETED = 2000


@pytest.mark.parametrize("interpreted", (False, True))
def test_hypot3_is_math_hypot_bit_for_bit(interpreted):
    """Over 35 decades of magnitude, with zeros, subnormals, infinities and NaN."""
    fn = hypot3.py_func if interpreted else hypot3
    n = HYPOT_SAMPLES_INTERPRETED if interpreted else HYPOT_SAMPLES
    rng = np.random.default_rng(5)
    values = rng.normal(size=(n, 3)) * np.exp(rng.uniform(-70.0, 10.0, size=(n, 3)))
    values[::5, 1] = 0.0
    special = [
        (0.0, 0.0, 0.0), (-0.0, 0.0, -0.0), (5e-324, 0.0, 1e-310), (1e-310, -2e-309, 3e-320),
        (np.inf, np.nan, 1.0), (np.nan, 1.0, 2.0), (-np.inf, 0.0, 0.0), (1e300, 1e300, 1e300),
        (3.0, 4.0, 12.0), (1.0, 1e-300, 0.0),
    ]  # fmt: skip
    for a, b, c in [*values.tolist(), *special]:
        expected, got = math.hypot(a, b, c), fn(a, b, c)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (a, b, c)


# angles [rad] about which log3 takes each of its branches: the series near 0, acos, the
# expansion near pi and the singular axis at pi
LOG3_ANGLES = (1e-9, 1e-6, 1e-4, 2e-3, 3e-3, 1e-2, 0.3, 1.0, 3.0, np.pi - 1e-3, np.pi - 1e-6, np.pi)
LOG3_SAMPLES = 1000  # per angle, compiled
LOG3_SAMPLES_INTERPRETED = 50  # per angle
NOT_ORTHONORMAL = 1e-9  # noise on half the matrices: log3 renormalizes them first


@pytest.mark.parametrize("interpreted", (False, True))
def test_log3_into_is_pinocchio_log3_bit_for_bit(interpreted):
    fn = log3_into.py_func if interpreted else log3_into
    rng = np.random.default_rng(13)
    out = np.zeros(3)
    samples = LOG3_SAMPLES_INTERPRETED if interpreted else LOG3_SAMPLES
    for angle in LOG3_ANGLES:
        for k in range(samples):
            axis = rng.normal(size=3)
            rotation = pin.exp3(axis * (angle / np.linalg.norm(axis)))
            if k % 2:
                rotation = rotation + rng.normal(scale=NOT_ORTHONORMAL, size=(3, 3))
            fn(np.ascontiguousarray(rotation), out)
            np.testing.assert_array_equal(out, pin.log3(rotation))


def test_clip_joints_is_np_clip_and_says_whether_it_clipped():
    rng = np.random.default_rng(5)
    lower, upper = -np.ones(12), np.ones(12)
    for scale in (0.5, 2.0):
        joints = rng.normal(scale=scale, size=12)
        expected = np.clip(joints, lower, upper)
        outside = bool((joints < lower).any() or (joints > upper).any())
        for fn in (clip_joints, clip_joints.py_func):
            got = joints.copy()
            assert fn(got, lower, upper) == outside
            np.testing.assert_array_equal(got, expected)


def test_correction_configuration_is_the_measured_base_and_the_mixed_joints():
    rng = np.random.default_rng(29)
    measured, joints, base = rng.normal(size=19), rng.normal(size=12), rng.normal(size=12)
    joints[3] = -0.0  # a signed zero stays as it is where nothing is added
    leg = np.array([6, 7, 8, 9, 10, 11], dtype=np.intp)
    offsets = rng.normal(size=6)
    mixed = joints.copy()
    mixed[leg] = base[leg] + offsets
    for fn in (correction_configuration, correction_configuration.py_func):
        for mix, expected in ((False, joints), (True, mixed)):
            q = np.full(19, np.nan)
            fn(q, measured, joints, leg, base, offsets, mix)
            assert np.array_equal(q[:7], measured[:7])
            assert np.array_equal(q[7:].view(np.int64), expected.view(np.int64))


def test_leg_limits_hit_is_the_active_set_round_of_sole_correction():
    rng = np.random.default_rng(11)
    leg = np.array([1, 3, 4, 6, 7, 9])
    lower, upper = -0.5 * np.ones(6), 0.5 * np.ones(6)
    for _ in range(50):
        joints = rng.normal(scale=0.4, size=12)
        step = rng.normal(scale=0.3, size=6)
        held0 = rng.uniform(size=6) < 0.3
        after = joints[leg] + step
        out = ((after < lower) & (step < 0.0)) | ((after > upper) & (step > 0.0))
        for fn in (leg_limits_hit, leg_limits_hit.py_func):
            held = held0.copy()
            assert fn(joints, leg, step, lower, upper, held) == bool((out & ~held0).any())
            np.testing.assert_array_equal(held, held0 | out)


def test_sole_error_is_the_position_difference_log3_and_the_leg_columns():
    rng = np.random.default_rng(17)
    frame_jacobian = np.asfortranarray(rng.normal(size=(6, 18)))
    leg = np.array([6, 7, 8, 9, 10, 11])
    target, position = rng.normal(size=3), rng.normal(size=3)
    rotation = pin.exp3(rng.normal(scale=0.2, size=3))
    for matrix in (rotation, np.asfortranarray(rotation).T):  # a product, a transposed view
        expected = np.concatenate([target - position, pin.log3(matrix)])
        for fn in (sole_error, sole_error.py_func):
            error, jac = np.empty(6), np.empty((6, leg.size), order="F")
            fn(error, target, position, matrix, frame_jacobian, leg, jac)
            np.testing.assert_array_equal(error, expected)
            np.testing.assert_array_equal(jac, frame_jacobian[:, 6 + leg])


QUATERNION_ANGLES = (1e-6, 0.1, 1.0, 2.5, 3.1, np.pi)  # [rad]: the trace positive and not
QUATERNION_SAMPLES = 500  # per angle


def test_measured_configuration_is_pinocchio_quaternion_and_the_copies_bit_for_bit():
    rng = np.random.default_rng(19)
    position, joints = rng.normal(size=3), rng.normal(size=12)
    for angle in QUATERNION_ANGLES:
        for k in range(QUATERNION_SAMPLES):
            axis = rng.normal(size=3)
            rotation = pin.exp3(axis * (angle / np.linalg.norm(axis)))
            if k % 2:
                rotation = rotation + rng.normal(scale=NOT_ORTHONORMAL, size=(3, 3))
            rotation = np.ascontiguousarray(rotation)
            expected = np.concatenate([position, pin.Quaternion(rotation).coeffs(), joints])
            fns = (measured_configuration,)
            if k < 10:
                fns += (measured_configuration.py_func,)
            for fn in fns:
                q = np.zeros(19)
                fn(q, position, rotation, joints)
                np.testing.assert_array_equal(q, expected)


DIFFERENCE_DRAWS = 30000  # random pairs of configurations per robot, compiled
DIFFERENCE_DRAWS_INTERPRETED = 2000


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("interpreted", (False, True))
def test_difference_into_is_pinocchio_difference_bit_for_bit(robot, interpreted):
    """On pairs one step apart (steps of 1e-12 to 3: both of log3's and log6's series
    branches), pairs far apart (quaternions of either sign) and equal pairs."""
    model = WholeBodyIK(load_robot_model(robot)).model
    fn = difference_into.py_func if interpreted else difference_into
    rng = np.random.default_rng(47)
    out = np.zeros(model.nv)
    for n in range(DIFFERENCE_DRAWS_INTERPRETED if interpreted else DIFFERENCE_DRAWS):
        q0 = pin.randomConfiguration(model)
        q0[:3] = rng.normal(size=3)
        v = rng.normal(size=model.nv) * 10.0 ** rng.uniform(-12.0, 0.5)
        if n % 97 == 0:
            v[3:6] = 0.0
        q1 = pin.integrate(model, q0, v) if n % 5 else pin.randomConfiguration(model)
        if n % 89 == 0:
            q1 = q0.copy()
        fn(q0, q1, out)
        assert out.tobytes() == pin.difference(model, q0, q1).tobytes(), (q0, q1)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_step_forms_its_velocity_over_the_given_time_bit_for_bit(robot):
    """With ``velocity_over``, each step not clamped leaves ``pin.difference(q, q_new) / dt``
    in ``velocity`` and says so (``velocity_ready``)."""
    ik = WholeBodyIK(load_robot_model(robot))
    tracker, dt = ik._tracker, 0.005
    tracker.velocity_over(dt)
    rng = np.random.default_rng(53)
    com, left, right = (tracker.views[k].copy() for k in (0, 1, 3))
    ready = 0
    for _ in range(20):
        q = ik.last_solution
        shift = rng.normal(scale=0.01, size=3)
        q_new = ik.advance(com + shift, left + shift, IDENTITY_ROTATION, right + shift,
                           IDENTITY_ROTATION, IDENTITY_ROTATION)  # fmt: skip
        if tracker.velocity_ready:
            ready += 1
            expected = pin.difference(ik.model, q, q_new)
            expected /= dt
            assert tracker.velocity.tobytes() == expected.tobytes()
    assert ready > 0


REACH_SAMPLES = 4000  # random upright sole targets about the reach, compiled
REACH_SAMPLES_INTERPRETED = 300


@pytest.mark.parametrize("interpreted", (False, True))
def test_the_reach_check_of_upright_soles_is_foot_reachs_bit_for_bit(interpreted):
    """``REACH``: the kernel refuses exactly the targets ``FootReach.check`` refuses, with its
    separation to the bit and nothing else done; ``track`` raises its message and keeps the
    warm start."""
    fn = track_system.py_func if interpreted else track_system
    ik = WholeBodyIK(load_robot_model())
    tracker, reach = ik._tracker, ik.reach
    table, ints, named = _tables(tracker)
    addresses, _kept = _addresses(tracker)
    q, upright = ik.home_configuration(), IDENTITY_ROTATION
    rng = np.random.default_rng(47)
    refused = 0
    for _ in range(REACH_SAMPLES_INTERPRETED if interpreted else REACH_SAMPLES):
        left, right = rng.normal(scale=0.6, size=3), rng.normal(scale=0.6, size=3)
        named["error"][:] = 7.0
        got = _call(fn, table, ints, addresses, (left, left, right), UNREAD_ROTATIONS, q, -1,
                    REACH)  # fmt: skip
        try:
            reach.check(left, upright, right, upright)
        except IKError:
            refused += 1
            a = reach.sole_to_ankle.tolist()
            d = [(lv + av) - (rv + av) for lv, rv, av in zip(left, right, a, strict=True)]
            assert got[0] == math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            assert got[5] == OUT_OF_REACH
        else:
            assert got[5] == 0
        assert (named["error"] == 7.0).all()  # nothing else written
    assert 0 < refused < (REACH_SAMPLES_INTERPRETED if interpreted else REACH_SAMPLES)
    before = ik.last_solution
    com = np.array([0.0, 0.0, 0.8])
    far, near = np.array([0.0, 2.0, 0.0]), np.array([0.0, -0.1, 0.0])
    with pytest.raises(IKError) as raised:
        ik.track_arrays(com, far, upright, near, upright, upright)
    with pytest.raises(IKError) as expected:
        reach.check(far, upright, near, upright)
    assert str(raised.value) == str(expected.value)
    assert ik.last_solution.tobytes() == before.tobytes()

"""The measured kinematics' kernels give numpy's products and solves bit for bit, compiled (SciPy's
BLAS and LAPACK through numba) or interpreted (numpy's calls)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from walker.kinematics.ik_kernels import leg_limits_hit
from walker.kinematics.whole_body_kernels import contact_torques, sole_step
from walker.linalg import solve

SOLE_DRAWS = 4000  # random sole steps compared with numpy's, per leg size
LEG_SIZES = (6, 6, 4, 7)  # six-joint legs (both robots' and most draws), and others
NV = 18 + 23  # the humanoid's velocities: leg columns anywhere in a wide Jacobian
DAMPING = 1e-3  # sole_correction's default


def _numpy_sole_step(error, target, position, rotation, frame_jacobian, leg, damping_squared):
    """``sole_correction``'s step as numpy forms it (the Python the kernel replaces)."""
    error = np.concatenate([target - position, pin.log3(rotation)])
    jac = np.asfortranarray(frame_jacobian[:, 6 + leg])
    n = leg.size
    lhs = np.zeros((n, n))
    np.matmul(jac.T, jac, out=lhs)
    lhs.ravel()[:: n + 1] += damping_squared
    return error, jac, solve(lhs, np.matmul(jac.T, error, out=np.zeros(n)))


def _draw(rng: np.random.Generator, n: int):
    frame_jacobian = np.asfortranarray(rng.normal(size=(6, NV)) * rng.uniform(0.05, 1.0))
    leg = rng.choice(NV - 6, size=n, replace=False).astype(np.intp)
    target, position = rng.normal(size=3), rng.normal(scale=0.3, size=3)
    rotation = np.ascontiguousarray(pin.exp3(rng.normal(scale=0.3, size=3)))
    return target, position, rotation, frame_jacobian, leg


def _buffers(n: int):
    return (
        np.zeros(6),
        np.zeros((6, n), order="F"),
        np.zeros((n, n), order="F"),
        np.zeros(n),
        np.zeros(n, dtype=np.int32),
        np.zeros(n, dtype=bool),
    )


def test_sole_step_is_numpys_normal_equations_bit_for_bit():
    rng = np.random.default_rng(23)
    no_limits = np.zeros(0)
    for n in LEG_SIZES:
        for draw in range(SOLE_DRAWS):
            target, position, rotation, frame_jacobian, leg = _draw(rng, n)
            expected = _numpy_sole_step(
                None, target, position, rotation, frame_jacobian, leg, DAMPING**2
            )
            fns = (sole_step, sole_step.py_func) if draw < 50 else (sole_step,)
            for fn in fns:
                error, jac, normal, step, pivots, held = _buffers(n)
                status = fn(
                    error, target, position, rotation, frame_jacobian, leg, jac, normal, step,
                    pivots, DAMPING**2, np.zeros(NV - 6), no_limits, no_limits, held,
                )  # fmt: skip
                assert status == 0
                np.testing.assert_array_equal(error, expected[0])
                np.testing.assert_array_equal(jac, expected[1])
                assert np.array_equal(step.view(np.int64), expected[2].view(np.int64))


def test_sole_step_holds_the_joints_its_step_takes_past_a_limit():
    rng = np.random.default_rng(29)
    n = 6
    hits = 0
    for _ in range(200):
        target, position, rotation, frame_jacobian, leg = _draw(rng, n)
        joints = rng.normal(scale=0.2, size=NV - 6)
        lower, upper = -0.3 * np.ones(n), 0.3 * np.ones(n)
        _, _, step = _numpy_sole_step(
            None, target, position, rotation, frame_jacobian, leg, DAMPING**2
        )
        expected_held = np.zeros(n, dtype=bool)
        expected = leg_limits_hit.py_func(joints, leg, step, lower, upper, expected_held)
        hits += expected
        for fn in (sole_step, sole_step.py_func):
            error, jac, normal, out, pivots, held = _buffers(n)
            held[:] = True  # cleared by the kernel
            status = fn(
                error, target, position, rotation, frame_jacobian, leg, jac, normal, out,
                pivots, DAMPING**2, joints, lower, upper, held,
            )  # fmt: skip
            assert status == int(expected)
            np.testing.assert_array_equal(held, expected_held)
    assert 0 < hits < 200  # both outcomes were drawn


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's solve of a zero matrix
def test_sole_step_reports_singular_normal_equations():
    n = 6
    target, position = np.zeros(3), np.zeros(3)
    rotation = np.eye(3)
    frame_jacobian = np.zeros((6, NV), order="F")  # J = 0 and no damping: a zero matrix
    leg = np.arange(n, dtype=np.intp)
    for fn in (sole_step, sole_step.py_func):
        error, jac, normal, step, pivots, held = _buffers(n)
        empty = np.zeros(0)
        status = fn(
            error, target, position, rotation, frame_jacobian, leg, jac, normal, step, pivots,
            0.0, np.zeros(NV - 6), empty, empty, held,
        )  # fmt: skip
        assert status == -1


CONTACT_DRAWS = 2000  # random contact inverse dynamics per number of soles and robot
ROBOT_VELOCITIES = (18, 41)  # the biped's and the humanoid's nv


def _numpy_contact_torques(upper, acceleration, gravity, jacobians, wrenches):
    """``contact_inverse_dynamics``'s arithmetic as numpy forms it (the Python the kernel
    replaces: np.vstack, np.dot on the non-contiguous base block, np.linalg.lstsq)."""
    mass = np.triu(upper) + np.triu(upper, 1).T
    generalized = np.dot(mass, acceleration) + gravity
    k = len(jacobians)
    if not k:
        return generalized
    stacked, planned = np.vstack(jacobians), np.concatenate(wrenches)
    base = stacked[:, :6].T
    residual = generalized[:6] - np.dot(base, planned)
    rcond = np.finfo(np.float64).eps * max(6, 6 * k)
    planned = planned + np.linalg.lstsq(base, residual, rcond=rcond)[0]
    return generalized - np.dot(stacked.T, planned)


def _contact_buffers(nv: int, k: int):
    return dict(
        mass=np.zeros((nv, nv)),
        generalized=np.zeros(nv),
        stacked=np.zeros((6 * k, nv)),
        planned=np.zeros(6 * k),
        base=np.zeros((6, 6 * k)),
        factor=np.zeros((6, 6 * k), order="F"),
        work=np.zeros(max(6, 6 * k)),
        singular=np.zeros(6),
        rank=np.zeros(1, dtype=np.int32),
        reaction=np.zeros(nv),
    )


@pytest.mark.parametrize("nv", ROBOT_VELOCITIES)
@pytest.mark.parametrize("k", (0, 1, 2))
def test_contact_torques_are_numpys_inverse_dynamics_bit_for_bit(nv, k):
    rng = np.random.default_rng(31 + 3 * nv + k)
    unused_jacobian, unused_wrench = np.zeros((6, nv)), np.zeros(6)
    for draw in range(CONTACT_DRAWS):
        square = rng.normal(size=(nv, nv))
        upper = np.triu(square @ square.T + nv * np.eye(nv))  # crba's triangle, zeros below
        acceleration = rng.normal(scale=3.0, size=nv)
        gravity = rng.normal(scale=20.0, size=nv)
        jacobians = [rng.normal(size=(6, nv)) for _ in range(k)]
        wrenches = [rng.normal(scale=50.0, size=6) for _ in range(k)]
        expected = _numpy_contact_torques(upper, acceleration, gravity, jacobians, wrenches)
        padded_j = jacobians + [unused_jacobian] * (2 - k)
        padded_w = wrenches + [unused_wrench] * (2 - k)
        rcond = np.finfo(np.float64).eps * max(6, 6 * k)
        fns = (contact_torques, contact_torques.py_func) if draw < 20 else (contact_torques,)
        for fn in fns:
            b = _contact_buffers(nv, k)
            info = fn(
                upper, b["mass"], acceleration, gravity, b["generalized"], *padded_j, *padded_w,
                b["stacked"], b["planned"], b["base"], b["factor"], b["work"], b["singular"],
                b["rank"], rcond, b["reaction"],
            )  # fmt: skip
            assert info == 0
            assert np.array_equal(b["generalized"].view(np.int64), expected.view(np.int64))

"""The IK step's normal equations through SciPy's BLAS and LAPACK addresses are scipy.linalg's
f2py calls bit for bit, compiled or interpreted."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg.blas import dsyrk
from scipy.linalg.lapack import dposv

from walker.jit import kernel
from walker.kinematics.lapack import ROUTINES, fortran_ints, normal_solve_into

DRAWS = 3000  # random systems per robot size
SIZES = ((18, 18), (41, 41), (30, 24))  # (rows, nv): the biped's, the humanoid's, a tall one
DAMPINGS = (1e-6, 1.234e-3, 0.1)


@kernel
def normal_solve(jacobian, error, normal, rhs, routines, ints):
    """``normal_solve_into`` compiled on its own (``track_system`` compiles it into itself)."""
    return normal_solve_into(jacobian, error, normal, rhs, routines, ints)


def _f2py_step(jacobian, error, normal):
    """``IKTracker._newton_step``'s calls as scipy.linalg makes them."""
    normal = normal.copy(order="F")
    dsyrk(1.0, jacobian.T, 1.0, normal, 0, 0, 1)
    rhs = np.dot(jacobian.T, error)
    _, dv, info = dposv(normal, rhs, 0, 1, 1)
    return dv, info, normal


@pytest.mark.parametrize(("rows", "nv"), SIZES)
def test_normal_solve_is_scipys_dsyrk_dgemv_and_dposv_bit_for_bit(rows, nv):
    rng = np.random.default_rng(rows * 100 + nv)
    for draw in range(DRAWS):
        jacobian = rng.normal(size=(rows, nv)) * rng.uniform(0.1, 2.0)
        error = rng.normal(scale=1e-2, size=rows)
        damped = np.zeros((nv, nv), order="F")
        damped[np.diag_indices(nv)] = DAMPINGS[draw % len(DAMPINGS)]
        expected, expected_info, factor = _f2py_step(jacobian, error, damped)
        fns = (normal_solve, normal_solve.py_func) if draw < 20 else (normal_solve,)
        for fn in fns:
            normal, rhs = damped.copy(order="F"), np.zeros(nv)
            info = fn(jacobian, error, normal, rhs, ROUTINES, fortran_ints())
            assert info == expected_info == 0
            assert np.array_equal(rhs.view(np.int64), expected.view(np.int64))
            assert np.array_equal(normal, factor)  # the same Cholesky factor in place


def test_normal_solve_reports_a_matrix_that_is_not_positive_definite():
    nv = 18
    jacobian, error = np.zeros((nv, nv)), np.ones(nv)
    for fn in (normal_solve, normal_solve.py_func):
        normal = np.zeros((nv, nv), order="F")  # J = 0 and no damping
        info = fn(jacobian, error, normal, np.zeros(nv), ROUTINES, fortran_ints())
        assert info > 0


def test_routines_are_addresses_in_this_process():
    assert ROUTINES.shape == (3,)
    assert (ROUTINES != 0).all()
    assert not ROUTINES.flags.writeable

"""The control path's fast replacements of library calls give the libraries' answers to the bit.

Each one skips only a library's Python around the same arithmetic (``walker.linalg.solve``:
``np.linalg.solve``; ``walker.planning.swing._hermite``: scipy's ``CubicHermiteSpline``; the step
timing chords: ``np.linspace`` and ``np.diff``; the step timing QP: ``qpsolvers.solve_qp`` with
daqp), so they are tested against the libraries
themselves, on drawn inputs, with ``array_equal``: equal values, not close ones.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from walker.control.step_timing import CHORD_SPACING, QP_SOLVER, StepTimingProblem, solve_qp
from walker.linalg import solve
from walker.planning.swing import _clamped_height, _hermite

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(n=st.integers(1, 8), k=st.integers(0, 3), seed=st.integers(0, 2**32 - 1))
def test_solve_is_numpys_solve_to_the_bit(n, k, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) + n * np.eye(n)
    b = rng.normal(size=n) if k == 0 else rng.normal(size=(n, k))
    assert np.array_equal(solve(a, b), np.linalg.solve(a, b))


def test_solve_refuses_a_singular_matrix_as_numpy_does():
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError):
        solve(np.zeros((3, 3)), np.ones(3))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    gaps=st.lists(st.floats(1e-3, 2.0), min_size=1, max_size=3),
    start=st.floats(-5.0, 5.0),
    planar=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_hermite_pieces_are_scipys_cubic_hermite_spline_to_the_bit(gaps, start, planar, seed):
    rng = np.random.default_rng(seed)
    x = start + np.concatenate([[0.0], np.cumsum(gaps)])
    shape = (x.size, 2) if planar else (x.size,)
    y, dydx = rng.normal(size=shape), rng.normal(size=shape)
    t = np.concatenate([rng.uniform(x[0], x[-1], 9), x])
    ours, theirs = _hermite(x, y, dydx), CubicHermiteSpline(x, y, dydx, axis=0)
    for nu in (0, 1):
        assert np.array_equal(ours(t, nu), theirs(t, nu))


def test_times_that_do_not_increase_are_refused_as_scipy_refuses_them():
    with pytest.raises(ValueError, match="strictly increasing"):
        _hermite([1.0, 1.0], [0.0, 1.0], [0.0, 0.0])


def test_the_clamped_height_is_scipys_clamped_spline_built_once_per_exact_input():
    t = np.linspace(2.0, 2.8, 81)
    shared = _clamped_height(2.0, 2.8, 0.05)
    fresh = CubicSpline([2.0, 2.4, 2.8], [0.0, 0.05, 0.0], bc_type="clamped")
    assert np.array_equal(shared(t), fresh(t)) and np.array_equal(shared(t, 1), fresh(t, 1))
    assert _clamped_height(2.0, 2.8, 0.05) is shared
    assert _clamped_height(math.nextafter(2.0, 3.0), 2.8, 0.05) is not shared  # one bit apart


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    t_min=st.floats(1e-3, 1.5),
    span=st.one_of(st.just(0.0), st.floats(1e-7, 3.0)),
    omega=st.floats(2.0, 4.0),
)
def test_the_chords_are_the_linspace_and_diff_expressions_to_the_bit(t_min, span, omega):
    problem = StepTimingProblem(
        omega=omega, dcm=np.zeros(2), zmp=np.zeros(2), landing_nominal=np.zeros(2),
        offset_nominal=np.zeros(2), time_left_nominal=0.5, landing_lower=-np.ones(2),
        landing_upper=np.ones(2), time_left_min=t_min, time_left_max=t_min + span,
        swing_foot=np.zeros(2),
    )  # fmt: skip
    a, k = problem.chords()
    t_lo, t_hi = problem.time_left_min, problem.time_left_max
    if t_hi - t_lo <= 0.0:
        assert np.array_equal(a, [t_lo]) and np.array_equal(k, [0.0])
        return
    pieces = max(1, math.ceil((t_hi - t_lo) / CHORD_SPACING - 1e-9))
    knots = np.linspace(t_lo, t_hi, pieces + 1)
    taus = np.exp(omega * knots)
    slope = np.diff(knots) / np.diff(taus)
    assert np.array_equal(k, slope)
    assert np.array_equal(a, knots[:-1] - slope * taus[:-1])


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    n=st.integers(2, 13),
    n_ineq=st.integers(0, 24),
    n_eq=st.integers(1, 4),
    tight=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_timing_qp_is_qpsolvers_daqp_to_the_bit(n, n_ineq, n_eq, tight, seed):
    import qpsolvers

    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n))
    p = m @ m.T + np.eye(n)
    q = rng.normal(size=n)
    g = rng.normal(size=(n_ineq, n)) if n_ineq else None
    h = rng.uniform(-0.5 if tight else 0.5, 2.0, n_ineq) if n_ineq else None
    a, b = rng.normal(size=(min(n_eq, n), n)), rng.normal(size=min(n_eq, n))
    lb, ub = -rng.uniform(0.1, 3.0, n), rng.uniform(0.1, 3.0, n)  # infeasible ones too: None
    theirs = qpsolvers.solve_qp(p, q, G=g, h=h, A=a, b=b, lb=lb, ub=ub, solver=QP_SOLVER)
    ours = solve_qp(p, q, g, h, a, b, lb, ub)
    assert (ours is None) == (theirs is None)
    if ours is not None:
        assert np.array_equal(ours, theirs)

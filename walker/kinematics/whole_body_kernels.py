"""Compiled kernels of the measured kinematics' per-tick solves (``walker.jit.kernel``).

``MeasuredKinematics.sole_correction`` and ``contact_inverse_dynamics`` take a Pinocchio
Jacobian or two and then a handful of small products and one LAPACK solve; each kernel here is
all of that arithmetic after Pinocchio, in one call. The products are numba's ``np.dot``, which
calls the same BLAS routines (``dgemm``, ``dgemv``) on the same operands as numpy's ``@`` and
``np.dot``; the solves are the LAPACK routines numpy's ``np.linalg.solve`` (``dgesv``) and
``np.linalg.lstsq`` (``dgelsd``) call, reached through numba's own LAPACK entry points
(``numba_xgesv``, ``numba_ez_gelsd``: SciPy's LAPACK) rather than through ``np.linalg``'s
overloads, whose checks and copies cost seconds of first compile. The results are numpy's to the
bit: the tests compare each kernel with its interpreted self (which makes numpy's calls) on many
random operands of the real shapes.

Under ``WALKER_NO_JIT`` numba is not imported and ``solve_into``/``least_norm_into`` are the
plain functions, which call ``walker.linalg``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.jit import jit_enabled, kernel
from walker.kinematics.ik_kernels import leg_limits_hit, sole_error, symmetric_from_upper
from walker.linalg import least_norm, solve

__all__ = [
    "contact_torques",
    "dot_into",
    "gram_into",
    "least_norm_into",
    "sole_step",
    "solve_into",
    "transposed_dot_into",
]


def gram_into(a: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out[:] = a.T @ a`` for a Fortran-ordered (m, n) ``a`` and (n, n) ``out`` (Fortran
    order), as numpy forms it (``dsyrk`` on one buffer; compiled: ``dgemm``, the same sums)."""
    np.matmul(a.T, a, out=out)


def transposed_dot_into(
    a: NDArray[np.float64], x: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out[:] = a.T @ x`` for a Fortran-ordered (m, n) ``a`` and (m,) ``x``: ``dgemv``."""
    np.dot(a.T, x, out=out)


def dot_into(a: NDArray[np.float64], x: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out[:] = a @ x`` for a Fortran-ordered (m, n) ``a`` and (n,) ``x``: ``dgemv``."""
    np.dot(a, x, out=out)


def solve_into(a: NDArray[np.float64], b: NDArray[np.float64], pivots: NDArray[np.int32]) -> int:
    """``b[:] = np.linalg.solve(a, b)`` for a Fortran-ordered (n, n) ``a`` (overwritten by its
    LU factors when compiled) and (n,) ``b``: LAPACK's ``dgesv``, ``pivots`` (n) its scratch.
    Returns ``dgesv``'s ``info``: 0, or positive for a singular ``a`` (``b`` then undefined)."""
    try:
        b[:] = solve(a, b)
    except np.linalg.LinAlgError:
        return 1
    return 0


def least_norm_into(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    singular: NDArray[np.float64],
    rank: NDArray[np.int32],
    rcond: float,
) -> int:
    """``b[:n] = np.linalg.lstsq(a, b[:m], rcond)[0]`` for a Fortran-ordered (m, n) ``a`` with
    m <= n and (n,) ``b``: LAPACK's ``dgelsd``, which works in place (``a`` overwritten when
    compiled), ``singular`` (m) and ``rank`` (1) its other outputs. Returns 0, or ``dgelsd``'s
    nonzero ``info`` (no convergence: ``b`` then undefined)."""
    try:
        b[:] = least_norm(a, b[: a.shape[0]], rcond)
    except np.linalg.LinAlgError:
        return 1
    return 0


if jit_enabled():
    from numba.core import types
    from numba.extending import overload
    from numba.np.linalg import ensure_blas, ensure_lapack

    ensure_blas()
    ensure_lapack()
    _pointer, _size, _char = types.voidptr, types.intp, types.char
    # numba's entry points to SciPy's BLAS and LAPACK (numba/_lapack.c), as np.dot and
    # np.linalg.solve reach them: kind ("d"), then the Fortran routine's arguments
    _xxgemm = types.ExternalFunction(
        "numba_xxgemm",
        types.intc(
            _char, _char, _char, _size, _size, _size, _pointer, _pointer, _size, _pointer,
            _size, _pointer, _pointer, _size,
        ),
    )  # fmt: skip
    _xxgemv = types.ExternalFunction(
        "numba_xxgemv",
        types.intc(
            _char, _char, _size, _size, _pointer, _pointer, _size, _pointer, _pointer, _pointer
        ),
    )
    _xgesv = types.ExternalFunction(
        "numba_xgesv",
        types.intc(_char, _size, _size, _pointer, _size, _pointer, _pointer, _size),
    )
    _xgelsd = types.ExternalFunction(
        "numba_ez_gelsd",
        types.intc(
            _char, _size, _size, _size, _pointer, _size, _pointer, _size, _pointer,
            types.float64, _pointer,
        ),
    )  # fmt: skip
    _KIND, _TRANSPOSED, _PLAIN = ord("d"), ord("t"), ord("n")

    @overload(gram_into)
    def _gram_into_compiled(a, out):  # type: ignore[no-untyped-def]
        def impl(a, out):  # type: ignore[no-untyped-def]
            m, n = a.shape
            scalars = np.array((1.0, 0.0))  # alpha, beta
            _xxgemm(
                _KIND, _TRANSPOSED, _PLAIN, n, n, m, scalars.ctypes, a.ctypes, m, a.ctypes, m,
                scalars[1:].ctypes, out.ctypes, n,
            )  # fmt: skip

        return impl

    @overload(transposed_dot_into)
    def _transposed_dot_into_compiled(a, x, out):  # type: ignore[no-untyped-def]
        def impl(a, x, out):  # type: ignore[no-untyped-def]
            m, n = a.shape
            scalars = np.array((1.0, 0.0))
            _xxgemv(
                _KIND, _TRANSPOSED, m, n, scalars.ctypes, a.ctypes, m, x.ctypes,
                scalars[1:].ctypes, out.ctypes,
            )  # fmt: skip

        return impl

    @overload(dot_into)
    def _dot_into_compiled(a, x, out):  # type: ignore[no-untyped-def]
        def impl(a, x, out):  # type: ignore[no-untyped-def]
            m, n = a.shape
            scalars = np.array((1.0, 0.0))
            _xxgemv(
                _KIND, _PLAIN, m, n, scalars.ctypes, a.ctypes, m, x.ctypes, scalars[1:].ctypes,
                out.ctypes,
            )  # fmt: skip

        return impl

    @overload(least_norm_into)
    def _least_norm_into_compiled(a, b, singular, rank, rcond):  # type: ignore[no-untyped-def]
        def impl(a, b, singular, rank, rcond):  # type: ignore[no-untyped-def]
            m, n = a.shape
            return _xgelsd(
                _KIND, m, n, 1, a.ctypes, m, b.ctypes, n, singular.ctypes, rcond, rank.ctypes
            )

        return impl

    @overload(solve_into)
    def _solve_into_compiled(a, b, pivots):  # type: ignore[no-untyped-def]
        def impl(a, b, pivots):  # type: ignore[no-untyped-def]
            n = a.shape[0]
            return _xgesv(_KIND, n, 1, a.ctypes, n, pivots.ctypes, b.ctypes, n)

        return impl


@kernel
def sole_step(
    error: NDArray[np.float64],
    target: NDArray[np.float64],
    position: NDArray[np.float64],
    rotation: NDArray[np.float64],
    frame_jacobian: NDArray[np.float64],
    leg: NDArray[np.intp],
    jacobian: NDArray[np.float64],
    normal: NDArray[np.float64],
    step: NDArray[np.float64],
    pivots: NDArray[np.int32],
    damping_squared: float,
    joints: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    held: NDArray[np.bool_],
) -> int:
    """``MeasuredKinematics.sole_correction``'s damped Gauss-Newton step on a sole's 6-D error,
    after Pinocchio's frame Jacobian: the error and the leg's columns (``sole_error``'s
    arguments, into ``error`` and ``jacobian``, (6, n) Fortran-ordered), then ``step`` (n) the
    solution of ``(J^T J + damping_squared I) step = J^T error``, ``normal`` (n, n) its scratch,
    and the first round of the active set (``leg_limits_hit``, ``held`` cleared first) for
    ``joints`` within ``lower``/``upper`` when ``lower`` is not empty.

    Returns 0 (the step is final), 1 (the step takes a joint past a limit: ``held`` marks
    which, and the caller solves again) or -1 (singular normal equations)."""
    sole_error(error, target, position, rotation, frame_jacobian, leg, jacobian)
    n = leg.size
    gram_into(jacobian, normal)
    for i in range(n):
        normal[i, i] += damping_squared
    transposed_dot_into(jacobian, error, step)
    if solve_into(normal, step, pivots) != 0:
        return -1
    if lower.size == 0:
        return 0
    for i in range(n):
        held[i] = False
    return 1 if leg_limits_hit(joints, leg, step, lower, upper, held) else 0


@kernel
def contact_torques(
    upper: NDArray[np.float64],
    mass: NDArray[np.float64],
    acceleration: NDArray[np.float64],
    gravity: NDArray[np.float64],
    generalized: NDArray[np.float64],
    first_jacobian: NDArray[np.float64],
    second_jacobian: NDArray[np.float64],
    first_wrench: NDArray[np.float64],
    second_wrench: NDArray[np.float64],
    stacked: NDArray[np.float64],
    planned: NDArray[np.float64],
    base: NDArray[np.float64],
    factor: NDArray[np.float64],
    work: NDArray[np.float64],
    singular: NDArray[np.float64],
    rank: NDArray[np.int32],
    rcond: float,
    reaction: NDArray[np.float64],
) -> int:
    """``MeasuredKinematics.contact_inverse_dynamics`` after Pinocchio: ``generalized`` (nv)
    becomes ``M a + g - J^T f``, ``M`` the symmetric matrix of crba's ``upper`` triangle (into
    ``mass``, (nv, nv) C-ordered), for the k soles of the stacked ``stacked`` (6 k, nv)
    C-ordered Jacobian (rows: ``first_jacobian``, then ``second_jacobian``; (6, nv) each, the
    unused ones any of that shape) and the ``planned`` wrenches (6 k: ``first_wrench``, then
    ``second_wrench``) corrected by the least-norm change that makes the base rows hold:
    ``f = planned + lstsq(J_b^T, (M a + g)_b - J_b^T planned)``, ``J_b^T`` the (6, 6 k) base
    block (into ``base``, C-ordered as numpy's dot copies it, and ``factor``, Fortran-ordered,
    its LAPACK copy), ``work`` (6 k) the right-hand side and answer, ``singular`` and ``rank``
    ``dgelsd``'s, ``reaction`` (nv) ``J^T f``. Each product as numpy forms it on the arrays
    the Python held (``dgemv``, transposed for a C-ordered matrix). Returns 0, or ``dgelsd``'s
    nonzero ``info``."""
    nv = mass.shape[0]
    symmetric_from_upper(mass, upper)
    transposed_dot_into(mass.T, acceleration, generalized)  # M a, M C-ordered
    for i in range(nv):
        generalized[i] += gravity[i]
    rows = planned.size
    if rows == 0:
        return 0
    for row in range(rows // 6):
        jacobian = first_jacobian if row == 0 else second_jacobian
        wrench = first_wrench if row == 0 else second_wrench
        for i in range(6):
            planned[6 * row + i] = wrench[i]
            for j in range(nv):
                stacked[6 * row + i, j] = jacobian[i, j]
    for i in range(6):
        for r in range(rows):
            base[i, r] = stacked[r, i]
            factor[i, r] = stacked[r, i]
    residual = work[:6]
    for r in range(6, rows):  # dgelsd's room for the answer (not read)
        work[r] = 0.0
    transposed_dot_into(base.T, planned, residual)  # J_b^T planned, on numpy's C copy
    for i in range(6):
        residual[i] = generalized[i] - residual[i]
    info = least_norm_into(factor, work, singular, rank, rcond)
    if info != 0:
        return info
    for r in range(rows):
        planned[r] += work[r]
    dot_into(stacked.T, planned, reaction)  # J^T f, J C-ordered: its transpose Fortran's
    for i in range(nv):
        generalized[i] -= reaction[i]
    return 0

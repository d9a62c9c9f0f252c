"""The BLAS and LAPACK routines numpy calls, callable from compiled kernels (``walker.jit``).

Each function here is a plain Python function that makes numpy's (or SciPy's) call, and, when
numba is in use, an ``overload`` that numba compiles into the kernels calling it: the same
routine of SciPy's OpenBLAS on the same operands, without numpy's wrappers and copies, and
without ``np.linalg``'s numba overloads, whose checks and copies cost seconds of first compile.
The products are ``dgemm`` and ``dgemv`` (numba's ``numba_xxgemm``/``numba_xxgemv`` entry
points), the solves ``dgesv`` (``np.linalg.solve``'s, ``numba_xgesv``) and ``dgelsd``
(``np.linalg.lstsq``'s, ``numba_ez_gelsd``), and the IK step's ``dsyrk`` and ``dposv``
(``scipy.linalg.blas``/``lapack``'s) called at the addresses SciPy's ``cython_blas`` and
``cython_lapack`` export (``routines``: passed in at run time, so that the compiled code
caches). numpy's OpenBLAS and SciPy's are separate builds of one library: the tests compare
each kernel that uses these with its interpreted self on many random operands of the real
shapes, bit for bit.

Under ``WALKER_NO_JIT`` numba is not imported and only the plain functions exist.
"""

from __future__ import annotations

import ctypes

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.blas import dsyrk as _dsyrk
from scipy.linalg.lapack import dposv as _dposv

from walker.jit import jit_enabled
from walker.linalg import least_norm, solve

__all__ = [
    "FORTRAN_INTS",
    "ROUTINES",
    "gemv_into",
    "gram_into",
    "least_norm_into",
    "fortran_ints",
    "normal_solve_into",
    "routines",
    "solve_into",
]

# ``normal_solve_into``'s scalar arguments for Fortran (int32, by address): n, k, 1, info,
# and the characters "U" and "N"
FORTRAN_INTS = 6
_N, _K, _ONE, _INFO, _UPPER, _PLAIN_CHAR = range(FORTRAN_INTS)


def routines() -> NDArray[np.int64]:
    """The addresses of SciPy's ``dsyrk``, ``dgemv`` and ``dposv`` (its ``cython_blas`` and
    ``cython_lapack`` exports, each a capsule named by its C signature) for
    ``normal_solve_into``, in this process."""
    from scipy.linalg import cython_blas, cython_lapack

    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype = ctypes.c_char_p
    api.PyCapsule_GetName.argtypes = [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    capsules = (
        cython_blas.__pyx_capi__["dsyrk"],
        cython_blas.__pyx_capi__["dgemv"],
        cython_lapack.__pyx_capi__["dposv"],
    )
    addresses = [api.PyCapsule_GetPointer(c, api.PyCapsule_GetName(c)) for c in capsules]
    return np.array(addresses, dtype=np.int64)


# this process's addresses of them (read-only; a new process finds its own at import)
ROUTINES = routines()
ROUTINES.setflags(write=False)


def fortran_ints() -> NDArray[np.int32]:
    """``normal_solve_into``'s scratch of Fortran scalars."""
    ints = np.zeros(FORTRAN_INTS, dtype=np.int32)
    ints[_ONE], ints[_UPPER], ints[_PLAIN_CHAR] = 1, ord("U"), ord("N")
    return ints


def normal_solve_into(
    jacobian: NDArray[np.float64],
    error: NDArray[np.float64],
    normal: NDArray[np.float64],
    rhs: NDArray[np.float64],
    routines: NDArray[np.int64],
    ints: NDArray[np.int32],
) -> int:
    """The IK step's damped normal equations solved in place: ``normal`` (n, n, Fortran order,
    the damping's diagonal) gets ``J^T J`` added to its upper triangle (``dsyrk``, on the
    C-ordered (k, n) ``jacobian``), ``rhs`` (n) becomes ``J^T error`` (``dgemv``) and then the
    solution (``dposv``: Cholesky of the upper triangle). ``routines`` (``routines()``)
    and ``ints`` (``fortran_ints()``) are the compiled call's. Returns
    ``dposv``'s ``info``: 0, or positive for a matrix that is not positive definite."""
    # f2py's wrappers parse positional arguments faster than keywords: dsyrk(alpha, a, beta,
    # c, trans, lower, overwrite_c), dposv(a, b, lower, overwrite_a, overwrite_b)
    _dsyrk(1.0, jacobian.T, 1.0, normal, 0, 0, 1)
    np.dot(jacobian.T, error, out=rhs)
    return int(_dposv(normal, rhs, 0, 1, 1)[2])


def gram_into(a: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out[:] = a.T @ a`` for a Fortran-ordered (m, n) ``a`` and (n, n) ``out`` (Fortran
    order), as numpy forms it (``dsyrk`` on one buffer; compiled: ``dgemm``, the same sums)."""
    np.matmul(a.T, a, out=out)


def gemv_into(
    transposed: bool, a: NDArray[np.float64], x: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out[:] = a.T @ x`` when ``transposed``, else ``a @ x``, for a Fortran-ordered (m, n)
    ``a``: ``dgemv`` (numpy's for ``np.dot`` of that matrix, or of a C-ordered one, ``a.T``)."""
    np.dot(a.T if transposed else a, x, out=out)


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
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic, overload
    from numba.np.linalg import ensure_blas, ensure_lapack

    ensure_blas()
    ensure_lapack()
    _pointer, _size, _char = types.intp, types.intp, types.char  # addresses as ints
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

    @intrinsic
    def _alpha_beta(typingctx):  # type: ignore[no-untyped-def]
        """The address of a stack pair (1.0, 0.0): BLAS's alpha and beta, by address."""

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            pair = cgutils.alloca_once(builder, ir.DoubleType(), size=2)
            builder.store(ir.Constant(ir.DoubleType(), 1.0), pair)
            builder.store(
                ir.Constant(ir.DoubleType(), 0.0),
                builder.gep(pair, [ir.Constant(ir.IntType(32), 1)]),
            )
            return builder.ptrtoint(pair, context.get_value_type(types.intp))

        return types.intp(), codegen

    @overload(gram_into)
    def _gram_into_compiled(a, out):  # type: ignore[no-untyped-def]
        def impl(a, out):  # type: ignore[no-untyped-def]
            m, n = a.shape
            scalars = _alpha_beta()
            _xxgemm(
                _KIND, _TRANSPOSED, _PLAIN, n, n, m, scalars, a.ctypes.data, m, a.ctypes.data, m,
                scalars + 8, out.ctypes.data, n,
            )  # fmt: skip

        return impl

    @overload(gemv_into)
    def _gemv_into_compiled(transposed, a, x, out):  # type: ignore[no-untyped-def]
        def impl(transposed, a, x, out):  # type: ignore[no-untyped-def]
            m, n = a.shape
            scalars = _alpha_beta()
            _xxgemv(
                _KIND, _TRANSPOSED if transposed else _PLAIN, m, n, scalars, a.ctypes.data, m,
                x.ctypes.data, scalars + 8, out.ctypes.data,
            )  # fmt: skip

        return impl

    @overload(least_norm_into)
    def _least_norm_into_compiled(a, b, singular, rank, rcond):  # type: ignore[no-untyped-def]
        def impl(a, b, singular, rank, rcond):  # type: ignore[no-untyped-def]
            m, n = a.shape
            return _xgelsd(
                _KIND,
                m,
                n,
                1,
                a.ctypes.data,
                m,
                b.ctypes.data,
                n,
                singular.ctypes.data,
                rcond,
                rank.ctypes.data,
            )

        return impl

    @overload(solve_into)
    def _solve_into_compiled(a, b, pivots):  # type: ignore[no-untyped-def]
        def impl(a, b, pivots):  # type: ignore[no-untyped-def]
            n = a.shape[0]
            return _xgesv(_KIND, n, 1, a.ctypes.data, n, pivots.ctypes.data, b.ctypes.data, n)

        return impl

    @intrinsic
    def _call_at(typingctx, address, arguments):  # type: ignore[no-untyped-def]
        """Call the C function ``void f(void *, ...)`` at ``address`` (an int) with the data
        addresses ``arguments`` (a tuple of ints): a Fortran routine, every argument by
        address."""
        count = len(arguments)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            pointer = ir.IntType(8).as_pointer()
            function = ir.FunctionType(ir.VoidType(), [pointer] * count)
            callee = builder.inttoptr(args[0], function.as_pointer())
            values = [
                builder.inttoptr(builder.extract_value(args[1], i), pointer) for i in range(count)
            ]
            builder.call(callee, values)
            return context.get_dummy_value()

        return types.void(address, arguments), codegen

    @overload(normal_solve_into)
    def _normal_solve_into_compiled(  # type: ignore[no-untyped-def]
        jacobian, error, normal, rhs, routines, ints
    ):
        def impl(jacobian, error, normal, rhs, routines, ints):  # type: ignore[no-untyped-def]
            k, n = jacobian.shape  # as Fortran's: the (n, k) transpose, leading dimension n
            ints[_N], ints[_K] = n, k
            size, depth, one = ints[_N:].ctypes.data, ints[_K:].ctypes.data, ints[_ONE:].ctypes.data
            upper, plain = ints[_UPPER:].ctypes.data, ints[_PLAIN_CHAR:].ctypes.data
            alpha = _alpha_beta()  # 1.0, then 0.0 (beta) 8 bytes on
            beta = alpha + 8
            a, c, b = jacobian.ctypes.data, normal.ctypes.data, rhs.ctypes.data
            # dsyrk("U", "N", n, k, 1, J^T, n, 1, normal, n): normal += J^T J (upper)
            _call_at(routines[0], (upper, plain, size, depth, alpha, a, size, alpha, c, size))
            # dgemv("N", n, k, 1, J^T, n, error, 1, 0, rhs, 1): rhs = J^T error
            x = error.ctypes.data
            _call_at(routines[1], (plain, size, depth, alpha, a, size, x, one, beta, b, one))
            # dposv("U", n, 1, normal, n, rhs, n, info)
            info = ints[_INFO:].ctypes.data
            _call_at(routines[2], (upper, size, one, c, size, b, size, info))
            return ints[_INFO]

        return impl

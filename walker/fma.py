"""A fused multiply-add for kernels that must reproduce BLAS's small products bit for bit.

OpenBLAS (the wheel numpy and scipy ship) forms the 2-term dot products of 2x2 matrix products
with one fused multiply-add: ``fma(a0, b0, a1 * b1)`` in a matrix-vector product (``gemv``),
``fma(a1, b1, a0 * b0)`` in a matrix-matrix product (``gemm``), each rounded once where
``a0 * b0 + a1 * b1`` rounds twice. A kernel that replaces such a product writes it with
:func:`fma` in the same order, so that its floats are numpy's: the control tick's
(``walker.control.tick_kernels``) and the IK step's (``walker.kinematics.ik_kernels``: a target
rotation times a measured one's transpose, ``dgemm``'s three-term sums).

Compiled (numba), :func:`fma` is LLVM's ``llvm.fma.f64``: one instruction where the CPU has it,
a correctly rounded library call where not. Interpreted (``WALKER_NO_JIT=1``) it is computed
exactly in rationals and rounded once: slow, and the same floats.
"""

from __future__ import annotations

import math
from fractions import Fraction

from walker.jit import jit_enabled

__all__ = ["fma"]


def fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once (IEEE 754 fusedMultiplyAdd, round to nearest even)."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c  # inf and NaN come out as the fused operation gives them
    try:
        exact = Fraction(a) * Fraction(b) + Fraction(c)
        result = float(exact)
    except OverflowError:
        return a * b + c  # beyond the largest float: the same infinity
    if exact == 0:
        return a * b + c  # an exact zero: its sign as IEEE gives it (a * b is then exact)
    return result


def _register() -> None:
    """Teach numba that a kernel's call of :func:`fma` is the ``llvm.fma.f64`` intrinsic."""
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic, overload

    @intrinsic
    def _llvm_fma(typingctx, a, b, c):  # noqa: ARG001 (numba's signature)
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):  # noqa: ARG001
            double = ir.DoubleType()
            fnty = ir.FunctionType(double, [double, double, double])
            fn = builder.module.declare_intrinsic("llvm.fma", [double], fnty)
            return builder.call(fn, args)

        return sig, codegen

    @overload(fma)
    def _fma_overload(a, b, c):  # noqa: ARG001
        def impl(a, b, c):
            return _llvm_fma(float(a), float(b), float(c))

        return impl


if jit_enabled():
    _register()

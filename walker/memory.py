"""Arrays at a raw address, for kernels that read MuJoCo's and Pinocchio's arrays where they are.

A numba kernel's dispatch unboxes each array argument (about 70 ns each): a kernel that reads a
dozen of an ``MjData``'s arrays every tick spends more on its arguments than on its arithmetic.
MuJoCo allocates an ``MjData``'s arrays once, in one buffer that lives as long as the data, and
Pinocchio's ``Data`` keeps its Eigen arrays where it allocated them, so a caller can hand the
kernel one table of their addresses (``address_of``) instead, and the kernel makes each array
back with ``floats_at`` or ``int32s_at``: in Python (``WALKER_NO_JIT``, or a kernel's
``py_func``) a NumPy array over the memory through ``ctypes``, in a compiled kernel a numba
``carray`` over the same memory. Neither copies: the memory's owner must outlive the arrays and
the table (the MuJoCo robot keeps its ``MjData`` and the IK its Pinocchio data, and each makes
its table again on a copy's). Used by the MuJoCo robot's tick (``walker.sim.mujoco_kernels``),
the log (``walker.runner_kernels``) and the IK's step (``walker.kinematics.ik_kernels``).
"""

from __future__ import annotations

import ctypes

import numpy as np
from numpy.typing import NDArray

from walker.jit import jit_enabled

__all__ = ["address_of", "bytes_at", "floats_at", "int32s_at", "int64s_at"]


def address_of(array: NDArray) -> int:
    """The address of ``array``'s first entry."""
    return int(array.__array_interface__["data"][0])


def floats_at(address: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """The C-ordered float64 array of ``shape`` at ``address`` (no copy)."""
    pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_double))
    return np.ctypeslib.as_array(pointer, shape)


def int32s_at(address: int, shape: tuple[int, ...]) -> NDArray[np.int32]:
    """The C-ordered int32 array of ``shape`` at ``address`` (no copy)."""
    pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_int32))
    return np.ctypeslib.as_array(pointer, shape)


def int64s_at(address: int, shape: tuple[int, ...]) -> NDArray[np.int64]:
    """The C-ordered int64 array of ``shape`` at ``address`` (no copy)."""
    pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_int64))
    return np.ctypeslib.as_array(pointer, shape)


def bytes_at(address: int, shape: tuple[int, ...]) -> NDArray[np.uint8]:
    """The C-ordered uint8 array of ``shape`` at ``address`` (no copy): a NumPy bool array's
    bytes, 0 or 1 each."""
    pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_uint8))
    return np.ctypeslib.as_array(pointer, shape)


if jit_enabled():
    from llvmlite import ir
    from numba import carray, types
    from numba.extending import intrinsic, overload

    def _pointer_intrinsic(target, element):  # type: ignore[no-untyped-def]
        """An intrinsic that turns an integer address into a pointer to ``target``."""

        def pointer(typingctx, address):  # type: ignore[no-untyped-def]
            def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
                return builder.inttoptr(args[0], element.as_pointer())

            return types.CPointer(target)(address), codegen

        return intrinsic(pointer)

    def _carray_at(pointer):  # type: ignore[no-untyped-def]
        """The compiled body of a ``*_at`` function: a ``carray`` over ``pointer(address)``."""

        def typed(address, shape):  # type: ignore[no-untyped-def]
            def impl(address, shape):  # type: ignore[no-untyped-def]
                return carray(pointer(address), shape)

            return impl

        return typed

    for _at, _target, _element in (
        (floats_at, types.float64, ir.DoubleType()),
        (int32s_at, types.int32, ir.IntType(32)),
        (int64s_at, types.int64, ir.IntType(64)),
        (bytes_at, types.uint8, ir.IntType(8)),
    ):
        overload(_at)(_carray_at(_pointer_intrinsic(_target, _element)))

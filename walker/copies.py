"""Deep copies of objects whose arrays are views of one block.

``copy.deepcopy`` copies each view of an array into an array of its own, so a copy of an object
that lays several arrays out in one block (a plan's rows, the DCM tracker's state, which a
kernel reads as one array) would no longer have them in one block. ``copy_with_views`` copies
the block once and makes the copy's views of it where the original's are.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from typing import Any, TypeVar

from numpy.typing import NDArray

__all__ = ["copy_with_views"]

T = TypeVar("T")


def copy_with_views(
    obj: T, memo: dict[int, Any], block: NDArray | None, views: Iterable[NDArray]
) -> T:
    """A new object of ``obj``'s type holding a deep copy of each of its attributes (``memo``
    as ``copy.deepcopy`` passes it), with ``block`` copied once and each of ``views``
    (C-contiguous views of ``block``, which is one-dimensional and contiguous) a view of the copy
    at the same place: every attribute that is one of them, or ``block``, is that view in the
    copy. ``block`` None: the attributes are deep copied alone.

    Raises:
        ValueError: a view is not a contiguous view of ``block``.
    """
    new = object.__new__(type(obj))
    memo[id(obj)] = new
    if block is not None:
        own = memo[id(block)] = block.copy()
        start_of_block = block.__array_interface__["data"][0]
        for view in views:
            offset = view.__array_interface__["data"][0] - start_of_block
            start, size = offset // block.itemsize, view.size
            if (
                view.base is not block
                or not view.flags.c_contiguous
                or view.dtype != block.dtype
                or not 0 <= start <= block.size - size
            ):
                raise ValueError("copy_with_views: an array is not a contiguous view of the block")
            memo[id(view)] = own[start : start + size].reshape(view.shape)
    new.__dict__.update(copy.deepcopy(obj.__dict__, memo))
    return new

"""Arrays at a raw address are views of the memory there, in Python and in a kernel."""

from __future__ import annotations

import numpy as np

from walker.jit import kernel
from walker.memory import address_of, bytes_at, floats_at, int32s_at, int64s_at


@kernel
def _write_through(address: int, rows: int, value: float) -> float:
    """Writes ``value`` at row 1, column 2 of the (rows, 3) floats at ``address``; their sum."""
    a = floats_at(address, (rows, 3))
    a[1, 2] = value
    return a.sum()


@kernel
def _second_of_pairs(address: int, pairs: int) -> int:
    """The sum of the second int32 of each of the ``pairs`` pairs at ``address``."""
    return int32s_at(address, (pairs, 2))[:, 1].sum()


def test_floats_at_an_array_s_address_are_that_array_written_and_read_in_place():
    for fn in (_write_through, _write_through.py_func):
        a = np.arange(12.0).reshape(4, 3)
        before = a.sum()
        assert fn(address_of(a), 4, 100.0) == before - 5.0 + 100.0
        assert a[1, 2] == 100.0
    view = floats_at(address_of(a), (4, 3))
    assert np.shares_memory(view, a) and view.tolist() == a.tolist()


def test_int32s_at_read_every_other_entry_of_interleaved_pairs():
    pairs = np.array([[7, 1], [8, 2], [9, 3]], dtype=np.int32)
    for fn in (_second_of_pairs, _second_of_pairs.py_func):
        assert fn(address_of(pairs), 3) == 6
    assert int32s_at(address_of(pairs), (3, 2))[:, 0].tolist() == [7, 8, 9]


@kernel
def _store_flags(ints_address: int, flags_address: int, n: int, at: int) -> None:
    """Writes 7 at ``at`` of the ``n`` int64 and a true flag at ``at`` of the ``n`` bools."""
    int64s_at(ints_address, (n,))[at] = 7
    bytes_at(flags_address, (n,))[at] = 1


def test_int64s_and_bytes_at_store_into_int64_and_bool_arrays():
    for fn in (_store_flags, _store_flags.py_func):
        ints, flags = np.zeros(5, dtype=np.int64), np.zeros(5, dtype=bool)
        fn(address_of(ints), address_of(flags), 5, 3)
        assert ints.tolist() == [0, 0, 0, 7, 0]
        assert flags.tolist() == [False, False, False, True, False]

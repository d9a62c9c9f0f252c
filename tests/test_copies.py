"""walker.copies: a deep copy keeps an object's views of one block as views of its own block."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from walker.copies import copy_with_views


class _Blocked:
    def __init__(self) -> None:
        self.block = np.arange(10.0)
        self.head = self.block[0:2]
        self.square = self.block[2:6].reshape(2, 2)
        self.alias = self.head  # the same view under a second name
        self.other = np.ones(3)

    def __deepcopy__(self, memo: dict):
        return copy_with_views(self, memo, self.block, (self.head, self.square))


def test_the_copy_s_views_are_views_of_its_own_block_where_the_original_s_are():
    original = _Blocked()
    twin = copy.deepcopy(original)
    assert twin.block is not original.block
    np.testing.assert_array_equal(twin.block, original.block)
    assert twin.head.base is twin.block and twin.square.base is twin.block
    assert twin.alias is twin.head
    twin.block[:] = -1.0  # written through the block: seen in the copy's views alone
    assert twin.head.tolist() == [-1.0, -1.0] and twin.square.tolist() == [[-1.0] * 2] * 2
    assert original.head.tolist() == [0.0, 1.0] and original.square.tolist() == [[2, 3], [4, 5]]
    assert twin.other is not original.other and twin.other.tolist() == [1.0] * 3


def test_an_array_that_is_not_a_contiguous_view_of_the_block_is_refused():
    original = _Blocked()
    with pytest.raises(ValueError, match="not a contiguous view"):
        copy_with_views(original, {}, original.block, (original.other,))
    with pytest.raises(ValueError, match="not a contiguous view"):
        copy_with_views(original, {}, original.block, (original.block[::2],))


def test_without_a_block_the_attributes_are_deep_copied():
    original = _Blocked()
    twin = copy_with_views(original, {}, None, ())
    assert twin.head.base is not twin.block  # each view an array of its own, as deepcopy makes
    np.testing.assert_array_equal(twin.square, original.square)

"""walker.fma: a * b + c rounded once, interpreted (exact rationals) and compiled (llvm.fma)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from walker.fma import fma


def test_fma_rounds_once():
    """The interpreted fma is a * b + c exact, rounded once: (1 + 2^-30)(1 - 2^-30) - 1 is
    -2^-60, which a * b + c rounds to 0."""
    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert a * b + -1.0 == 0.0
    assert fma(a, b, -1.0) == -(2.0**-60)
    assert math.isnan(fma(math.inf, 0.0, 1.0)) and fma(1.0, 1.0, math.inf) == math.inf
    rng = np.random.default_rng(1)
    for x, y, z in rng.standard_normal((200, 3)).tolist():
        assert fma(x, y, z) == float(Fraction(x) * Fraction(y) + Fraction(z))


def test_the_compiled_fma_is_the_interpreted_one():
    numba = pytest.importorskip("numba")
    from walker.jit import jit_enabled

    if not jit_enabled():
        pytest.skip("WALKER_NO_JIT")

    @numba.njit
    def fused(x, y, z):
        return fma(x, y, z)

    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert fused(a, b, -1.0) == -(2.0**-60)
    rng = np.random.default_rng(2)
    for x, y, z in (rng.standard_normal((200, 3)) * [1.0, 1e3, 1e-3]).tolist():
        assert fused(x, y, z) == fma(x, y, z)

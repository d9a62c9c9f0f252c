"""Measurement noise: the paper's bounded Gaussian, drawn up front from a seeded generator."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["bounded_gaussian"]


def bounded_gaussian(
    rng: np.random.Generator, shape: tuple[int, ...], std: float, bound: float
) -> NDArray[np.float64]:
    """Zero-mean Gaussian samples with |v| <= bound (out-of-bound samples are redrawn).

    Redrawing (a truncated Gaussian) instead of clipping keeps samples from piling up at the
    bound. With std 0 the result is all zeros.
    """
    if std <= 0.0:
        return np.zeros(shape)
    out = rng.normal(0.0, std, size=shape)
    bad = np.abs(out) > bound
    while np.any(bad):
        out[bad] = rng.normal(0.0, std, size=int(bad.sum()))
        bad = np.abs(out) > bound
    return out

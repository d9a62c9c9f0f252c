"""ZMP planner (eq. 4): constant on the stance foot in single support, a linear ramp in double support."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["zmp_segments", "zmp_at"]


def zmp_segments(
    support: NDArray[np.float64],
    next_support: NDArray[np.float64],
    single_support_duration: float,
    double_support_duration: float,
) -> list[tuple[float, float, NDArray[np.float64], NDArray[np.float64]]]:
    """Piecewise-linear ZMP of one phase, in phase time (0 at the start of the phase).

    eq. (4): p = f_i for 0 <= t < Tss, then p = f_i + (f_{i+1} - f_i) (t - Tss) / Tds up to Tss + Tds.

    Returns:
        Segments (t_begin, t_end, p_begin, p_end), zero-length segments omitted.
    """
    segments = []
    if single_support_duration > 0:
        segments.append((0.0, single_support_duration, support, support))
    if double_support_duration > 0:
        end = single_support_duration + double_support_duration
        segments.append((single_support_duration, end, support, next_support))
    return segments


def zmp_at(
    phase_time: NDArray[np.float64],
    support: NDArray[np.float64],
    next_support: NDArray[np.float64],
    single_support_duration: float,
    double_support_duration: float,
) -> NDArray[np.float64]:
    """ZMP reference at the given phase times [m], shape (len(phase_time), 2). eq. (4)."""
    t = np.asarray(phase_time, dtype=float)[:, None]
    if double_support_duration <= 0:
        return np.broadcast_to(support, (t.shape[0], 2)).copy()
    ramp = np.clip((t - single_support_duration) / double_support_duration, 0.0, 1.0)
    return support + ramp * (next_support - support)

"""Swing-foot trajectories: cubic splines (scipy) that start and end with zero velocity."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline

__all__ = ["swing_trajectory"]


def swing_trajectory(
    t: NDArray[np.float64],
    t_begin: float,
    t_land: float,
    start: NDArray[np.float64],
    land: NDArray[np.float64],
    step_height: float,
    start_velocity: NDArray[np.float64] | None = None,
    t_liftoff: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Swing-foot position and velocity at times ``t`` [m, m/s], each shape (len(t), 3).

    The horizontal path is a cubic Hermite spline from ``start`` (with ``start_velocity``, zero by
    default) at ``t_begin`` to ``land`` at ``t_land`` with zero velocity. The height is a clamped
    cubic spline through 0 at lift-off, ``step_height`` half-way and 0 at touch-down. ``t_liftoff``
    (default ``t_begin``) is when the foot left the ground: a re-planned swing keeps its height
    profile while its horizontal target moves.
    """
    t = np.clip(np.asarray(t, dtype=float), t_begin, t_land)
    v0 = np.zeros(2) if start_velocity is None else np.asarray(start_velocity, dtype=float)
    horizontal = CubicHermiteSpline(
        [t_begin, t_land], np.vstack([start, land]), np.vstack([v0, np.zeros(2)]), axis=0
    )
    t_up = t_begin if t_liftoff is None else t_liftoff
    vertical = CubicSpline(
        [t_up, 0.5 * (t_up + t_land), t_land], [0.0, step_height, 0.0], bc_type="clamped"
    )
    pos = np.empty((t.size, 3))
    vel = np.empty((t.size, 3))
    pos[:, :2] = horizontal(t)
    vel[:, :2] = horizontal(t, 1)
    pos[:, 2] = vertical(t)
    vel[:, 2] = vertical(t, 1)
    return pos, vel

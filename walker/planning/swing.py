"""Swing-foot trajectories: cubic splines (scipy) that start and end with zero velocity."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly
from scipy.linalg.lapack import dgtsv as _gtsv

try:  # the compiled evaluation PPoly.__call__ runs (its private module)
    from scipy.interpolate import _ppoly
except ImportError:  # pragma: no cover - a scipy without it: PPoly's own call
    _ppoly = None

__all__ = ["SwingPath", "swing_trajectory", "swing_yaw", "smooth_step", "HORIZONTAL_FRACTION"]

HORIZONTAL_FRACTION = 0.8  # of the swing: the foot is over its landing point by then


class SwingPath:
    """A swing foot's path: position and velocity at any times [m, m/s].

    The horizontal path is a cubic Hermite spline from ``start`` (with ``start_velocity``, zero by
    default) at ``t_begin`` to ``land`` with zero velocity, reached ``horizontal_fraction`` of the
    way from ``t_begin`` to ``t_land`` (at least 20 ms after ``t_begin``); the foot then only
    comes down. A swing re-planned late therefore still has most of what is left of it to get
    there (measured from lift-off, a landing moved late in the swing would leave the foot a few
    ticks to get there: dragged back at metres per second, it would come down early and short).
    The height is a clamped cubic spline through 0 at lift-off, ``step_height`` half-way and 0 at
    touch-down. ``t_liftoff`` (default ``t_begin``) is when the foot left the ground: a re-planned
    swing keeps its height profile while its horizontal target moves.

    ``start_vertical`` (height [m], vertical velocity [m/s] at ``t_begin``) re-plans a swing whose
    landing time may have moved (step timing adaptation): the height is re-planned from that state,
    through ``step_height`` half-way between lift-off and ``t_land`` if that is still ahead, and
    down to 0 with zero velocity at ``t_land`` (cubic Hermite pieces; a descent too fast to stop
    above the floor is slowed to the fastest that does), and the foot is over ``land``
    ``horizontal_fraction`` of the way from ``t_begin`` to ``t_land``.

    The splines are built once; each call evaluates them entry by entry, so the rows of a call
    on part of the times are bit for bit those of a call on all of them. The Hermite pieces are
    scipy's ``CubicHermiteSpline`` built without its input checks (``_hermite``), and the clamped
    height profile is built once per (lift-off, touch-down, height) (``_clamped_height``): a
    controller that re-plans a swing every few ticks builds a path each time.
    """

    def __init__(
        self,
        t_begin: float,
        t_land: float,
        start: NDArray[np.float64],
        land: NDArray[np.float64],
        step_height: float,
        start_velocity: NDArray[np.float64] | None = None,
        t_liftoff: float | None = None,
        horizontal_fraction: float = HORIZONTAL_FRACTION,
        start_vertical: NDArray[np.float64] | None = None,
    ) -> None:
        v0 = np.zeros(2) if start_velocity is None else np.asarray(start_velocity, dtype=float)
        t_up = t_begin if t_liftoff is None else t_liftoff
        # the foot is over its landing point before it comes down, so a touch-down a few
        # milliseconds early does not drag it along the floor
        t_over = max(
            t_begin + horizontal_fraction * (t_land - t_begin), min(t_begin + 0.02, t_land)
        )
        self.t_begin, self.t_land, self.t_over = t_begin, t_land, t_over
        self._horizontal = _Evaluator(_hermite([t_begin, t_over], [start, land], [v0, (0.0, 0.0)]))
        if start_vertical is None:
            self._vertical = _clamped_height(float(t_up), float(t_land), float(step_height))
        else:
            z0, vz0 = float(start_vertical[0]), float(start_vertical[1])
            t_apex = 0.5 * (t_up + t_land)
            if t_begin < t_apex - 1e-9:  # still rising: up to the apex half-way, then down
                self._vertical = _Evaluator(
                    _hermite([t_begin, t_apex, t_land], [z0, step_height, 0.0], [vz0, 0.0, 0.0])
                )
            else:  # coming down: from where the foot is
                span = t_land - t_begin
                # z(s) = (1 - s)^2 (z0 (1 + 2 s) + vz0 span s) stays >= 0 iff vz0 span >= -3 z0
                vz0 = max(vz0, -3.0 * max(z0, 0.0) / span) if span > 0 else 0.0
                self._vertical = _Evaluator(
                    _hermite([t_begin, max(t_land, t_begin + 1e-9)], [z0, 0.0], [vz0, 0.0])
                )

    def __call__(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position and velocity at times ``t`` [m, m/s], each shape (len(t), 3)."""
        # np.clip's arithmetic (max, then min) without its wrapper
        t = np.minimum(np.maximum(np.asarray(t, dtype=float), self.t_begin), self.t_land)
        t_over = self.t_over
        pos = np.empty((t.size, 3))
        vel = np.empty((t.size, 3))
        th = np.minimum(t, t_over)
        pos[:, :2] = self._horizontal(th)
        vel[:, :2] = np.where((t < t_over)[:, None], self._horizontal(th, 1), 0.0)
        pos[:, 2] = self._vertical(t)
        vel[:, 2] = self._vertical(t, 1)
        return pos, vel


class _Evaluator:
    """A ``PPoly``'s values (``nu`` = 0) or derivative (1) at increasing or any float64 times
    ``t`` (1-D, C-contiguous), by the compiled routine ``PPoly.__call__`` runs
    (``scipy.interpolate._ppoly.evaluate``) on the same coefficients, breakpoints and
    extrapolation: the same floats, without the call's checks, copies and reshapes (a fill
    of a re-planned swing evaluates four)."""

    __slots__ = ("_poly", "_c", "_x", "_extrapolate", "_width", "_shape")

    def __init__(self, poly: PPoly) -> None:
        c = poly.c
        self._poly = poly
        self._c = np.ascontiguousarray(c.reshape(c.shape[0], c.shape[1], -1))
        self._x = np.ascontiguousarray(poly.x, dtype=np.float64)
        self._extrapolate = poly.extrapolate
        self._width = self._c.shape[2]
        self._shape = c.shape[2:]

    def __call__(self, t: NDArray[np.float64], nu: int = 0) -> NDArray[np.float64]:
        if _ppoly is None or not isinstance(self._extrapolate, bool):  # pragma: no cover
            return self._poly(t, nu)
        n = t.shape[0]
        out = np.empty((n, self._width))
        _ppoly.evaluate(self._c, self._x, t, nu, self._extrapolate, out)
        return out.reshape((n, *self._shape))


def _hermite(x: Any, y: Any, dydx: Any) -> PPoly:
    """``CubicHermiteSpline(x, y, dydx)`` (axis 0), bit for bit, without its input checks.

    The coefficients are scipy's own expressions (``scipy.interpolate.CubicHermiteSpline``),
    each an elementwise operation rounded once, formed here in Python floats in the same order
    (a NumPy call per 2-vector costs more than the arithmetic), and ``PPoly.construct_fast``
    skips the validation that costs most of the constructor (about 100 us, and a re-planned
    swing builds two). Times that are not strictly increasing, or values that are not finite,
    go to scipy's constructor, which refuses them as it always did.
    """
    xs = [float(v) for v in x]
    (ys, one_d), (ds, _) = _rows(y), _rows(dydx)
    dxs = [b - a for a, b in zip(xs[:-1], xs[1:], strict=True)]
    if not (
        all(dx > 0.0 for dx in dxs)
        and all(math.isfinite(v) for row in ys for v in row)
        and all(math.isfinite(v) for row in ds for v in row)
    ):
        return CubicHermiteSpline(np.asarray(x, float), np.asarray(y, float), dydx, axis=0)
    c = np.empty((4, len(dxs), len(ys[0])))
    for i, dx in enumerate(dxs):
        for j, (y0, y1, d0, d1) in enumerate(zip(ys[i], ys[i + 1], ds[i], ds[i + 1], strict=True)):
            slope = (y1 - y0) / dx
            t = (d0 + d1 - 2 * slope) / dx
            c[0, i, j] = t / dx
            c[1, i, j] = (slope - d0) / dx - t
            c[2, i, j] = d0
            c[3, i, j] = y0
    if one_d:
        c = c.reshape(4, len(dxs))
    return PPoly.construct_fast(c, np.array(xs))


def _rows(values: Any) -> tuple[list[list[float]], bool]:
    """The rows of a 1-D (one value a row) or 2-D sequence or array as lists of floats, and
    whether it was 1-D."""
    if isinstance(values, np.ndarray):
        values = values.tolist()
    rows, one_d = [], False
    for row in values:
        if isinstance(row, np.ndarray):
            rows.append([float(v) for v in row.tolist()])
        elif isinstance(row, (list, tuple)):
            rows.append([float(v) for v in row])
        else:
            rows.append([float(row)])
            one_d = True
    return rows, one_d


def _clamped_height(t_up: float, t_land: float, step_height: float) -> _Evaluator:
    """The swing height: a clamped cubic spline through 0 at lift-off, ``step_height`` half-way
    and 0 at touch-down. Built once per exact (lift-off, touch-down, height), told apart to the
    bit (``float.hex``), and shared (it is only evaluated), so a swing re-planned for its landing
    point keeps the very same one."""
    return _clamped_height_exact(t_up.hex(), t_land.hex(), step_height.hex())


@functools.lru_cache(maxsize=64)
def _clamped_height_exact(t_up: str, t_land: str, step_height: str) -> _Evaluator:
    up, land = float.fromhex(t_up), float.fromhex(t_land)
    return _Evaluator(_clamped_spline(up, 0.5 * (up + land), land, float.fromhex(step_height)))


def _clamped_spline(x0: float, x1: float, x2: float, height: float) -> PPoly:
    """``CubicSpline([x0, x1, x2], [0, height, 0], bc_type="clamped")``, bit for bit, without
    its input checks and array handling (about 200 us of a fresh walk's setup per swing).

    The rates at the knots solve the same tridiagonal system with the same LAPACK routine
    (``dgtsv``, which ``solve_banded`` calls for one band each side), its entries formed in
    Python floats as scipy's elementwise expressions form them (``dx``, ``slope``, the middle
    row's ``2 (dx0 + dx1)`` and ``3 (dx1 slope0 + dx0 slope1)``; the clamped rows are 1 with
    a zero right side); the pieces are then the Hermite spline of those rates (``_hermite``,
    as ``CubicSpline`` hands them to ``CubicHermiteSpline``). Knots that are not strictly
    increasing, or not finite, go to scipy's constructor, which refuses them as it always did.
    """
    dx0, dx1 = x1 - x0, x2 - x1
    if not (dx0 > 0.0 and dx1 > 0.0 and math.isfinite(x2 - x0) and math.isfinite(height)):
        return CubicSpline([x0, x1, x2], [0.0, height, 0.0], bc_type="clamped")
    slope0, slope1 = (height - 0.0) / dx0, (0.0 - height) / dx1
    _, _, _, rates, info = _gtsv(
        np.array([dx1, 0.0]),  # the lower band (scipy's A[-1, :-2] = dx[1:], the clamped 0)
        np.array([1.0, 2 * (dx0 + dx1), 1.0]),
        np.array([0.0, dx0]),  # the upper band (A[0, 1] = 0 clamped, A[0, 2:] = dx[:-1])
        np.array([[0.0], [3 * (dx1 * slope0 + dx0 * slope1)], [0.0]]),
        1, 1, 1, 1,
    )  # fmt: skip
    if info != 0:  # pragma: no cover - the system is diagonally dominant: never singular
        return CubicSpline([x0, x1, x2], [0.0, height, 0.0], bc_type="clamped")
    return _hermite([x0, x1, x2], [0.0, height, 0.0], rates[:, 0])


def swing_trajectory(
    t: NDArray[np.float64], *path: Any, **options: Any
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Swing-foot position and velocity at times ``t`` [m, m/s], each shape (len(t), 3), on
    ``SwingPath(*path, **options)``."""
    return SwingPath(*path, **options)(t)


def smooth_step(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """h(s) = 3 s^2 - 2 s^3 of ``s`` in [0, 1]: 0 to 1 with zero rate at both ends."""
    return s * s * (3.0 - 2.0 * s)


def swing_yaw(
    t: NDArray[np.float64],
    t_liftoff: float,
    t_land: float,
    yaw_liftoff: float,
    yaw_land: float,
    horizontal_fraction: float = HORIZONTAL_FRACTION,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Swing-foot heading and its rate at times ``t`` [rad, rad/s], each shape (len(t),).

    The heading moves from ``yaw_liftoff`` at ``t_liftoff`` to ``yaw_land`` with the smooth
    step h(s) = 3 s^2 - 2 s^3 of s = (t - t_liftoff) / (t_over - t_liftoff), reached at the
    same ``t_over`` as the horizontal path of a swing that has not been re-planned (``horizontal
    _fraction`` of the way to ``t_land``): the rate is zero at lift-off and once the foot points
    where it lands, and the foot comes down already turned. A re-planned swing moves its landing
    point, never its heading, so the heading depends on the phase alone.
    """
    t = np.asarray(t, dtype=float)
    t_over = t_liftoff + horizontal_fraction * (t_land - t_liftoff)
    span = max(t_over - t_liftoff, 1e-12)
    s = np.clip((t - t_liftoff) / span, 0.0, 1.0)
    turn = yaw_land - yaw_liftoff
    yaw = np.where(s < 1.0, yaw_liftoff + turn * smooth_step(s), yaw_land)
    rate = turn * 6.0 * s * (1.0 - s) / span
    return yaw, rate

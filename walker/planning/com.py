"""COM planner: the LIPM solved as a boundary-value problem over each phase (eq. 5).

Within a phase the ZMP is piecewise linear (eq. 4). On a segment [a, b] with ZMP p(t) linear,
x(t) = p(t) + A sinh(w (t - a)) + B sinh(w (t - b)) solves x'' = w^2 (x - p) (eq. 1), because a
linear p is itself a particular solution. With one constant-ZMP segment and boundary values
x(t0) = x0, x(tf) = xf this is exactly eq. (5). With a double-support ramp the segments are joined
with continuous position and velocity.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from walker.linalg import solve

__all__ = [
    "ComPhase",
    "solve_com_phase",
    "solve_com_phases",
    "com_eq5",
    "velocity_responses",
]

Segment = tuple[float, float, NDArray[np.float64], NDArray[np.float64]]


def com_eq5(
    t: NDArray[np.float64] | float,
    p: float,
    x0: float,
    xf: float,
    t0: float,
    tf: float,
    omega: float,
) -> NDArray[np.float64]:
    """eq. (5) verbatim, for one plane and a constant ZMP ``p`` (used as the analytic reference)."""
    t = np.asarray(t, dtype=float)
    num = (p - xf) * np.sinh(omega * (t - t0)) + (x0 - p) * np.sinh(omega * (t - tf))
    return p + num / np.sinh(omega * (t0 - tf))


@dataclass(frozen=True)
class ComPhase:
    """The analytic COM of one phase, both planes.

    Attributes:
        t_start: world time of the phase start [s]; segment times are relative to it.
        segments: ZMP segments (a, b, p_a, p_b) in phase time.
        coeff_a: A per segment and plane, shape (n, 2).
        coeff_b: B per segment and plane, shape (n, 2).
        omega: LIPM natural frequency [1/s].
    """

    t_start: float
    segments: tuple[Segment, ...]
    coeff_a: NDArray[np.float64]
    coeff_b: NDArray[np.float64]
    omega: float

    def evaluate(
        self, t_world: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """ZMP, COM position and COM velocity at world times, each shape (len(t), 2)."""
        tau = self._phase_times(t_world)
        groups = self._segment_groups(tau)
        if groups and groups[0][1] is None:
            return self._on_segment(groups[0][0], tau[:, None])
        zmp = np.empty((tau.size, 2))
        pos = np.empty((tau.size, 2))
        vel = np.empty((tau.size, 2))
        for j, m in groups:
            zmp[m], pos[m], vel[m] = self._on_segment(j, tau[m][:, None])
        return zmp, pos, vel

    def _phase_times(self, t_world: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(t_world, dtype=float).reshape(-1) - self.t_start

    def _segment_groups(self, tau: NDArray[np.float64]) -> list[tuple[int, NDArray | None]]:
        return _segment_groups(self.segments, tau)

    def _on_segment(
        self, j: int, tj: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """ZMP, COM position and velocity at phase times ``tj`` (a column) on segment ``j``."""
        a, b, pa, pb = self.segments[j]
        w = self.omega
        # the slope and the arguments formed once for the sines and cosines both
        since_a = tj - a
        wa, wb = w * since_a, w * (tj - b)
        slope, ca, cb = (pb - pa) / (b - a), np.cosh(wa), np.cosh(wb)
        p = pa + slope * since_a
        coeff_a, coeff_b = self.coeff_a[j], self.coeff_b[j]
        pos = p + coeff_a * np.sinh(wa) + coeff_b * np.sinh(wb)
        return p, pos, slope + w * (coeff_a * ca + coeff_b * cb)


def _segment_groups(
    segments: tuple[Segment, ...], tau: NDArray[np.float64]
) -> list[tuple[int, NDArray | None]]:
    """(segment, mask of the times on it) for each segment a time is on; the mask is None
    when every time is on that one segment (the usual case: no double support, or a few
    neighbouring times)."""
    if len(segments) == 1:
        return [(0, None)]
    starts = np.array([s[0] for s in segments])
    idx = np.clip(np.searchsorted(starts, tau, side="right") - 1, 0, len(segments) - 1)
    if idx.size and bool((idx == idx[0]).all()):
        return [(int(idx[0]), None)]
    return [(j, m) for j in range(len(segments)) if np.any(m := idx == j)]


def _system(segments: tuple[Segment, ...], omega: float) -> NDArray[np.float64]:
    """The linear map from [A_0, B_0, A_1, B_1, ...] to the boundary and junction conditions
    (read only: shared by every phase of the same segment durations)."""
    return _system_of(tuple(b - a for a, b, _, _ in segments), omega)


@functools.lru_cache(maxsize=64)
def _system_of(dur: tuple[float, ...], omega: float) -> NDArray[np.float64]:
    """``_system`` of segments of durations ``dur`` [s]: it depends on nothing else, and every
    phase of a walk's nominal timing has the same ones (durations are positive: equal floats
    are equal bits)."""
    n = len(dur)
    m = np.zeros((2 * n, 2 * n))
    s = [np.sinh(omega * d) for d in dur]
    c = [np.cosh(omega * d) for d in dur]
    m[0, 1] = -s[0]  # x(start) = p_a0 - B_0 S_0
    m[1, 2 * n - 2] = s[-1]  # x(end) = p_bL + A_L S_L
    for j in range(n - 1):
        # position: p_bj + A_j S_j = p_a(j+1) - B_(j+1) S_(j+1)  (p is continuous)
        m[2 + 2 * j, 2 * j] = s[j]
        m[2 + 2 * j, 2 * j + 3] = s[j + 1]
        # velocity: pdot_j + w (A_j C_j + B_j) = pdot_(j+1) + w (A_(j+1) + B_(j+1) C_(j+1))
        m[3 + 2 * j, 2 * j] = omega * c[j]
        m[3 + 2 * j, 2 * j + 1] = omega
        m[3 + 2 * j, 2 * j + 2] = -omega
        m[3 + 2 * j, 2 * j + 3] = -omega * c[j + 1]
    m.setflags(write=False)
    return m


def solve_com_phase(
    t_start: float,
    segments: list[Segment],
    x0: NDArray[np.float64],
    xf: NDArray[np.float64],
    omega: float,
) -> ComPhase:
    """Solve the phase's boundary-value problem x(t_start) = x0, x(t_start + T) = xf (eq. 5)."""
    return solve_com_phases(t_start, segments, [(x0, xf)], omega)[0]


def velocity_responses(
    t_start: float,
    segments: list[Segment],
    boundary_values: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    omega: float,
    t_world: NDArray[np.float64],
) -> list[NDArray[np.float64]]:
    """The COM velocity at world times ``t_world`` (each (len(t), 2)) of
    ``solve_com_phases(t_start, segments, boundary_values, omega)``'s phases, bit for bit what
    each one's ``evaluate`` gives, without the ``ComPhase`` objects: the same system, solves and products (a
    re-plan asks this of every phase whose footsteps moved)."""
    segs = tuple(segments)
    system, slopes = _system(segs, omega), _junction_slopes(segs)
    rhs = np.empty((len(boundary_values), *slopes.shape))
    rhs[:] = slopes
    for i, (x0, xf) in enumerate(boundary_values):
        rhs[i, 0] = x0 - segs[0][2]
        rhs[i, 1] = xf - segs[-1][3]
    # one gufunc call, one LAPACK solve of ``system`` per boundary value set: each the floats
    # of its own call
    coeffs = solve(system, rhs)
    tau = np.asarray(t_world, dtype=float).reshape(-1) - t_start
    out = np.empty((len(boundary_values), tau.size, 2))
    for j, m in _segment_groups(segs, tau):
        a, b, pa, pb = segs[j]
        tj = tau[:, None] if m is None else tau[m][:, None]
        slope, ca, cb = (pb - pa) / (b - a), np.cosh(omega * (tj - a)), np.cosh(omega * (tj - b))
        # ComPhase._on_segment's velocity of every solution at once (elementwise: the same
        # roundings)
        v = slope + omega * (coeffs[:, 2 * j, None, :] * ca + coeffs[:, 2 * j + 1, None, :] * cb)
        if m is None:
            out[:] = v
        else:
            out[:, m] = v
    return list(out)


def _junction_slopes(segs: tuple[Segment, ...]) -> NDArray[np.float64]:
    """The right-hand side's junction rows: the change of the ZMP's slope at each junction."""
    n = len(segs)
    slopes = np.zeros((2 * n, 2))
    for j in range(n - 1):
        a0, b0, pa0, pb0 = segs[j]
        a1, b1, pa1, pb1 = segs[j + 1]
        slopes[3 + 2 * j] = (pb1 - pa1) / (b1 - a1) - (pb0 - pa0) / (b0 - a0)
    return slopes


def solve_com_phases(
    t_start: float,
    segments: list[Segment],
    boundary_values: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    omega: float,
) -> list[ComPhase]:
    """``solve_com_phase`` for each (x0, xf) of ``boundary_values``, on one phase's segments (its
    system matrix is built once; each solution is bit for bit ``solve_com_phase``'s)."""
    segs = tuple(segments)
    system, slopes = _system(segs, omega), _junction_slopes(segs)
    phases = []
    for x0, xf in boundary_values:
        rhs = slopes.copy()
        rhs[0] = x0 - segs[0][2]
        rhs[1] = xf - segs[-1][3]
        coeff = solve(system, rhs)
        phases.append(ComPhase(t_start, segs, coeff[0::2].copy(), coeff[1::2].copy(), omega))
    return phases

"""Step timing adaptation: the landing point and the time left in the step as one small QP.

Khadiv, Herzog, Moosavian, Righetti, "Walking control based on step timing adaptation" (IEEE T-RO
2020). With the ZMP held at the stance point ``p`` for the rest of the step, the DCM at touch-down
is xi_end = p + (xi - p) tau with tau = exp(omega T), T the time left: affine in tau. Its offset
from the landing point u, b = xi_end - u, is what the next step starts with. So the step can be
chosen by a QP in u, tau and b = b_nom + delta + s:

    minimise  w_u |u - u_nom|^2 + w_tau ((tau - tau_nom) / tau_nom)^2 + w_b |s|^2 (+ eps |delta|^2)
    s.t.      u + b - (xi - p) tau = p                          (the DCM dynamics, both planes)
              u_lower <= u <= u_upper                           (the leg's reach)
              exp(omega T_min) <= tau <= exp(omega T_max)       (swing time limits)
              |delta| <= margin                                 (the compliance margin)
              |d . (u - f)| <= v_eff h T_chord(tau), d in 4 directions   (swing-foot speed)

The offset may differ from its nominal by up to ``margin`` per plane at no cost (delta: what the
ankle takes back after touch-down, the paper's compliance margin); beyond it the difference costs
w_b like Khadiv's (b - b_nom)^2. With margin 0 it is Khadiv's cost, with his tau weight read as
w_tau / tau_nom^2.

The timing term is scaled by tau_nom: a change of the landing time by dT costs about
w_tau (omega dT)^2 however much of the step is left (tau itself is exp(omega T), which spans a
factor of 23 over a 1 s step). The speed constraint keeps the mean horizontal speed of the swing
foot, from where it is (f) to the landing, within ``max_speed`` over the fraction ``h`` of the time
left in which the re-planned swing spline travels; T is concave in tau, so a piecewise-linear
interpolant of T(tau) = ln(tau) / omega (the minimum of its chords), which lies below it, keeps the
constraint linear and on the safe side. The speed allowed is never less than what the current
plan already asks (``current_landing``, ``current_time_left``), so the step being walked stays a
feasible answer.

Solved with qpsolvers' daqp backend (a dual active-set solver for small dense QPs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CHORD_SPACING",
    "StepTimingWeights",
    "StepTimingProblem",
    "StepTimingSolution",
    "solve_step_timing",
    "QP_SOLVER",
]

QP_SOLVER = "daqp"
CHORD_SPACING = 0.1  # [s] between the knots of the piecewise-linear T(tau) in the speed bound
# The weight on delta relative to w_b: small enough to be free, large enough for a strictly convex
# QP (so its answer is unique).
_FREE_WEIGHT = 1e-6
# Swing-speed directions: the mean speed is bounded along each, an octagon around the foot.
_DIRECTIONS = np.array(
    [[1.0, 0.0], [0.0, 1.0], [math.sqrt(0.5), math.sqrt(0.5)], [math.sqrt(0.5), -math.sqrt(0.5)]]
)


@dataclass(frozen=True)
class StepTimingWeights:
    """Cost weights of the QP (see the module docstring)."""

    landing: float = 1.0  # [1/m^2]
    timing: float = 0.1  # on the relative change of tau, ~ (omega dT)^2
    offset: float = 10.0  # [1/m^2]


@dataclass(frozen=True)
class StepTimingProblem:
    """One tick's step-timing QP, world frame (feet never rotate).

    Attributes:
        omega: LIPM natural frequency [1/s].
        dcm: the DCM now [m], (2,).
        zmp: the point the ZMP is held at until touch-down [m], (2,).
        landing_nominal: u_nom [m], (2,).
        offset_nominal: b_nom, the DCM's offset from the landing at the end of the step [m], (2,).
        margin: how far the offset may differ from b_nom at no cost, per plane [m].
        time_left_nominal: T_nom: the nominal time left to touch-down [s] (may be <= 0 in a
            step that has already been stretched).
        landing_lower, landing_upper: the reach box of u [m], (2,) each.
        time_left_min, time_left_max: the bounds on T [s], 0 < min <= max.
        swing_foot: where the swing foot is now (horizontally) [m], (2,).
        max_speed: the largest mean horizontal speed of the swing foot [m/s] (inf: no limit).
        travel_fraction: the fraction of the time left in which the swing foot travels.
        current_landing, current_time_left: the step as planned now [m], [s]; the speed allowed
            is at least what it asks.
    """

    omega: float
    dcm: NDArray[np.float64]
    zmp: NDArray[np.float64]
    landing_nominal: NDArray[np.float64]
    offset_nominal: NDArray[np.float64]
    time_left_nominal: float
    landing_lower: NDArray[np.float64]
    landing_upper: NDArray[np.float64]
    time_left_min: float
    time_left_max: float
    swing_foot: NDArray[np.float64]
    margin: float = 0.0
    max_speed: float = math.inf
    travel_fraction: float = 1.0
    current_landing: NDArray[np.float64] | None = None
    current_time_left: float | None = None

    def chords(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lines T = a + k tau whose minimum interpolates T(tau) = ln(tau) / omega.

        Knots at most CHORD_SPACING apart in T between the bounds; T is concave in tau, so the
        interpolant lies below it (by at most omega CHORD_SPACING^2 / 8, 4 ms) and is the minimum of
        its pieces. Returns (a, k), one entry per piece.
        """
        t_lo, t_hi = self.time_left_min, self.time_left_max
        pieces = max(1, math.ceil((t_hi - t_lo) / CHORD_SPACING - 1e-9))
        if t_hi - t_lo <= 0.0:
            return np.array([t_lo]), np.array([0.0])
        knots = np.linspace(t_lo, t_hi, pieces + 1)
        taus = np.exp(self.omega * knots)
        slope = np.diff(knots) / np.diff(taus)
        return knots[:-1] - slope * taus[:-1], slope

    def chord_time(self, tau: float) -> float:
        """The interpolant of T(tau) at ``tau`` [s]: at most T, equal to it at every knot."""
        a, k = self.chords()
        return float(np.min(a + k * tau))


@dataclass(frozen=True)
class StepTimingSolution:
    """The QP's answer."""

    landing: NDArray[np.float64]  # u [m], (2,)
    tau: float  # exp(omega T)
    offset: NDArray[np.float64]  # b [m], (2,)
    time_left: float  # T = ln(tau) / omega [s]
    dcm_end: NDArray[np.float64]  # xi at touch-down = u + b [m], (2,)


def solve_step_timing(
    problem: StepTimingProblem, weights: StepTimingWeights = StepTimingWeights()
) -> StepTimingSolution | None:
    """Solve the step-timing QP; None when it has no solution (the caller keeps its plan)."""
    # imported here: qpsolvers takes most of a second to import, which only timing runs need
    import qpsolvers

    pr = problem
    w = pr.omega
    if not (0.0 < pr.time_left_min <= pr.time_left_max):
        raise ValueError("need 0 < time_left_min <= time_left_max")
    tau_nom = math.exp(w * pr.time_left_nominal)
    tau_lo, tau_hi = math.exp(w * pr.time_left_min), math.exp(w * pr.time_left_max)
    p = np.asarray(pr.zmp, dtype=float)
    rel = np.asarray(pr.dcm, dtype=float) - p  # xi - p
    b_nom = np.asarray(pr.offset_nominal, dtype=float)
    # x = (u_x, u_y, tau, s_x, s_y, delta_x, delta_y), b = b_nom + delta + s
    nominal = np.array([*pr.landing_nominal, tau_nom, 0.0, 0.0, 0.0, 0.0])
    w_s, w_d = weights.offset, weights.offset * _FREE_WEIGHT
    diag = np.array(
        [weights.landing, weights.landing, weights.timing / tau_nom**2, w_s, w_s, w_d, w_d]
    )
    cost_p = np.diag(diag)
    cost_q = -diag * nominal
    # u + delta + s - (xi - p) tau = p - b_nom
    eq_a = np.array(
        [[1.0, 0.0, -rel[0], 1.0, 0.0, 1.0, 0.0], [0.0, 1.0, -rel[1], 0.0, 1.0, 0.0, 1.0]]
    )
    eq_b = p - b_nom
    big = 1e9  # s is free: a bound no answer comes near
    m = pr.margin
    lower = np.array([*pr.landing_lower, tau_lo, -big, -big, -m, -m])
    upper = np.array([*pr.landing_upper, tau_hi, big, big, m, m])
    g, h = None, None
    if math.isfinite(pr.max_speed):
        # mean speed along d: |d . (u - f)| <= v h T_chord(tau), T_chord = min_j (a_j + k_j tau)
        speed = pr.max_speed
        f = np.asarray(pr.swing_foot, dtype=float)
        if pr.current_landing is not None and pr.current_time_left is not None:
            tau_now = min(max(math.exp(w * pr.current_time_left), tau_lo), tau_hi)
            travel = pr.travel_fraction * pr.chord_time(tau_now)
            need = float(np.max(np.abs(_DIRECTIONS @ (np.asarray(pr.current_landing) - f))))
            if need > 0.0:
                # what the current plan asks, a hair more so that rounding keeps it feasible
                speed = max(speed, need / travel * (1.0 + 1e-9))
        c = speed * pr.travel_fraction
        rows, rhs = [], []
        for a, k in zip(*pr.chords(), strict=True):
            for d in _DIRECTIONS:
                for sign in (1.0, -1.0):
                    # sign d.u - c k tau <= sign d.f + c a
                    rows.append([sign * d[0], sign * d[1], -c * k, 0.0, 0.0, 0.0, 0.0])
                    rhs.append(sign * float(d @ f) + c * a)
        g, h = np.array(rows), np.array(rhs)
    x = qpsolvers.solve_qp(
        cost_p, cost_q, G=g, h=h, A=eq_a, b=eq_b, lb=lower, ub=upper, solver=QP_SOLVER
    )
    if x is None or not np.all(np.isfinite(x)):
        return None
    tau = float(min(max(x[2], tau_lo), tau_hi))
    landing = x[:2].copy()
    offset = b_nom + x[3:5] + x[5:7]
    return StepTimingSolution(landing, tau, offset, math.log(tau) / w, landing + offset)

"""Step timing adaptation: the landing point and the time left in the step as one small QP.

Khadiv, Herzog, Moosavian, Righetti, "Walking control based on step timing adaptation" (IEEE T-RO
2020). With the ZMP held at the stance point ``p`` for the rest of the step, the DCM at touch-down
is xi_end = p + (xi - p) tau with tau = exp(omega T), T the time left: affine in tau. Its offset
from the landing point u, b = xi_end - u, is what the next step starts with. So the step can be
chosen by a QP in u, tau and b = b_nom + delta + s:

    minimise  w_u |u - u_nom|^2 + w_tau ((tau - tau_nom) / tau_nom)^2 + w_b |s|^2 (+ eps |delta|^2)
    s.t.      u + b - (xi - p) tau = p                          (the DCM dynamics, both planes)
              u_lower <= R^T (u - o) <= u_upper                 (the leg's reach, a box in the
                                                                 stance foot's frame o, R)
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

Two-step lookahead (``NextStep``): a landing that leaves the DCM where the *next* step cannot
catch it is no answer, however close its own offset is to b_nom. Toward the stance side that is
the rule, not the exception: the swing foot may not cross the stance leg, so the step after it
must do the catching (capture over two steps). With a next step, its landing
u2 = u2_nom + (u - u_nom) + d2 (the later steps move with this one, d2 in the next step's reach
box and clear of the foot that lands now) and its end-of-step offset b2 = xi2 - u2 join the QP.
The DCM xi2 at the next touch-down follows from xi at this one: the double support's ZMP moves
linearly from p to u (duration D), then stays on u for the single support S:

    xi(D) = e^{omega D} xi_td - (e^{omega D} - 1) p - kappa (u - p),  kappa = (e^{omega D} - 1 - omega D) / (omega D)
    xi2   = u + e^{omega S} (xi(D) - u)

which is affine in u and tau, so the problem stays a QP. Sideways the offset cost moves from b to
b2 = b2_nom + delta2 + s2 (w_b beyond the margin; b_y is then free: what matters is where it
leaves the step after), and d2 costs like u - u_nom. In the sagittal plane the cost stays on b:
nothing but the reach box stands between a forward or backward push and the step being taken, and
a terminal cost on b2_x lets the QP choose quick short steps that its next-step model holds
feasible but that no later step turns into a capture (with it the full body falls to forward
pushes that the one-step cost survives). b2_nom is what this model makes of
the nominal step, so a walk without a disturbance is still the QP's answer. The next step's
single support is tried at its nominal and at NEXT_STEP_LENGTHS - 1 lengths from its shortest
up, each QP adding the timing cost of that length; the cheapest answer is taken, and only this
step's landing and timing are committed: when the next step comes, its own QP chooses it.

Solved with daqp (a dual active-set solver for small dense QPs), handed the problem exactly as
qpsolvers' daqp interface hands it (``solve_qp``), without that interface's per-call checks.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from walker.planning.footsteps import rotation_2d

__all__ = [
    "CHORD_SPACING",
    "StepTimingWeights",
    "StepTimingProblem",
    "NextStep",
    "StepTimingSolution",
    "solve_step_timing",
    "solve_qp",
    "QP_SOLVER",
]

QP_SOLVER = "daqp"
NEXT_STEP_LENGTHS = 4  # the next step's single supports tried (two-step lookahead)
CHORD_SPACING = 0.1  # [s] between the knots of the piecewise-linear T(tau) in the speed bound
# The weight on delta relative to w_b: small enough to be free, large enough for a strictly convex
# QP (so its answer is unique).
_FREE_WEIGHT = 1e-6
# Swing-speed directions: the mean speed is bounded along each, an octagon around the foot.
_DIRECTIONS = np.array(
    [[1.0, 0.0], [0.0, 1.0], [math.sqrt(0.5), math.sqrt(0.5)], [math.sqrt(0.5), -math.sqrt(0.5)]]
)
_SIGNS = np.array([1.0, -1.0])
_BIG = 1e9  # a bound no answer comes near (a free variable)
_SIGNED = (_DIRECTIONS[:, None, :] * _SIGNS[None, :, None]).reshape(-1, 2)  # (8, 2): +-d
_SIGNS_TILED = np.tile(_SIGNS, _DIRECTIONS.shape[0])  # the sign of each row of _SIGNED
_COUNTS = np.arange(1024, dtype=np.float64)  # 0, 1, 2, ...: np.linspace's own ramp
_COUNTS.flags.writeable = False
_EYE2 = np.eye(2)
_EYE2.flags.writeable = False


@functools.cache
def _signed_tiled(pieces: int) -> NDArray[np.float64]:
    """_SIGNED stacked ``pieces`` times (one block per chord), made once per count (read-only)."""
    tiled = np.tile(_SIGNED, (pieces, 1))
    tiled.flags.writeable = False
    return tiled


@dataclass(frozen=True)
class StepTimingWeights:
    """Cost weights of the QP (see the module docstring)."""

    landing: float = 1.0  # [1/m^2]
    timing: float = 0.1  # on the relative change of tau, ~ (omega dT)^2
    offset: float = 10.0  # [1/m^2]


@dataclass(frozen=True)
class NextStep:
    """The step after the one being chosen (two-step lookahead), world frame.

    Attributes:
        landing_nominal: u2_nom [m], (2,): where it lands if this step lands at u_nom.
        lower, upper: bounds on R(yaw)^T d2, d2 = u2 - u2_nom - (u - u_nom) [m], (2,) each: the
            next step's reach box about the foot that lands now (whose heading is ``yaw``),
            moved by the nominal u2_nom - u_nom.
        double_support, single_support: its nominal phase lengths [s] (the ZMP from p to u,
            then on u).
        shortest: the shortest single support it can make [s] (``min_swing_time``), tried as
            well: a step that has to catch the DCM is a quick one.
        swing_from: where its swing foot starts (the present stance foot) [m], (2,); with the
            problem's ``max_speed`` its mean horizontal speed is bounded like this step's, over
            ``travel_fraction`` of its single support (None: no bound).
    """

    landing_nominal: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    double_support: float
    single_support: float
    shortest: float | None = None
    swing_from: NDArray[np.float64] | None = None
    yaw: float = 0.0  # [rad]: the frame of lower, upper

    def single_supports(self) -> list[float]:
        """The next step's single-support lengths the QP is solved for [s]: its nominal, and
        NEXT_STEP_LENGTHS - 1 more evenly from its shortest up."""
        if self.shortest is None or self.shortest >= self.single_support - 1e-9:
            return [self.single_support]
        more = np.linspace(self.shortest, self.single_support, NEXT_STEP_LENGTHS)[:-1]
        return [self.single_support, *(float(t) for t in more)]

    def dcm_map(self, omega: float, single_support: float) -> tuple[float, float, float]:
        """(c_u, c_tau, c_p): xi2 = c_u u + c_tau xi_td + c_p p, with xi_td the DCM at this
        step's touch-down, p the ZMP held until then and u the landing (module docstring)."""
        e_s = math.exp(omega * single_support)
        x = omega * self.double_support
        e_d = math.exp(x)
        kappa = math.expm1(x) / x - 1.0 if x > 0.0 else 0.0
        return 1.0 - e_s * (1.0 + kappa), e_s * e_d, e_s * (kappa + 1.0 - e_d)


@dataclass(frozen=True)
class StepTimingProblem:
    """One tick's step-timing QP, world frame; the reach boxes in their feet's frames.

    Attributes:
        omega: LIPM natural frequency [1/s].
        dcm: the DCM now [m], (2,).
        zmp: the point the ZMP is held at until touch-down [m], (2,).
        landing_nominal: u_nom [m], (2,).
        offset_nominal: b_nom, the DCM's offset from the landing at the end of the step [m], (2,).
        margin: how far the offset may differ from b_nom at no cost, per plane [m].
        time_left_nominal: T_nom: the nominal time left to touch-down [s] (may be <= 0 in a
            step that has already been stretched).
        landing_lower, landing_upper: the reach box of u [m], (2,) each, in the frame at
            ``reach_origin`` (default: the world's origin) turned by ``reach_yaw`` [rad]:
            bounds on R(reach_yaw)^T (u - reach_origin).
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
    next_step: NextStep | None = None
    reach_origin: NDArray[np.float64] | None = None
    reach_yaw: float = 0.0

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
        # np.linspace(t_lo, t_hi, pieces + 1) and np.diff, as they compute them, written out
        # (the step timing QP builds its chords every tick, and their Python costs most)
        step = (t_hi - t_lo) / pieces
        if pieces < _COUNTS.size and step != 0.0:
            knots = _COUNTS[: pieces + 1] * step + t_lo
            knots[-1] = t_hi
        else:  # (a denormal step, which np.linspace treats apart)
            knots = np.linspace(t_lo, t_hi, pieces + 1)
        taus = np.exp(self.omega * knots)
        slope = (knots[1:] - knots[:-1]) / (taus[1:] - taus[:-1])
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
    next_landing: NDArray[np.float64] | None = None  # u2 [m], (2,), with a next step
    next_offset: NDArray[np.float64] | None = None  # b2 [m], (2,), with a next step
    next_single_support: float | None = None  # the next step's single support it assumed [s]


def solve_step_timing(
    problem: StepTimingProblem, weights: StepTimingWeights = StepTimingWeights()
) -> StepTimingSolution | None:
    """Solve the step-timing QP; None when it has no solution (the caller keeps its plan).

    With a next step, one QP per single-support length it may take (``single_supports``); the
    answer is the one of least cost, that length's timing cost included."""
    pr = problem
    if not (0.0 < pr.time_left_min <= pr.time_left_max):
        raise ValueError("need 0 < time_left_min <= time_left_max")
    qp = _Qp(pr, weights)
    if pr.next_step is None:
        answer = qp.solve(None)
        return None if answer is None else answer[0]
    nominal = pr.next_step.single_support

    def timing_cost(single_support: float) -> float:
        tau_ratio = math.exp(pr.omega * (single_support - nominal))  # tau2 / tau2_nom
        return weights.timing * (tau_ratio - 1.0) ** 2

    # cheapest timing first: once the best total is at most a length's timing cost alone, no
    # later length can beat it (the QP's own cost is >= 0), and its QP need not be solved
    best: tuple[StepTimingSolution, float] | None = None
    for single_support in sorted(pr.next_step.single_supports(), key=timing_cost):
        extra = timing_cost(single_support)
        if best is not None and best[1] <= extra:
            break
        answer = qp.solve(single_support)
        if answer is None:
            continue
        cost = answer[1] + extra
        if best is None or cost < best[1]:
            best = (answer[0], cost)
    return None if best is None else best[0]


def solve_qp(
    p: NDArray[np.float64],
    q: NDArray[np.float64],
    g: NDArray[np.float64] | None,
    h: NDArray[np.float64] | None,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    lb: NDArray[np.float64],
    ub: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """``qpsolvers.solve_qp(p, q, G=g, h=h, A=a, b=b, lb=lb, ub=ub, solver="daqp")``, to the bit.

    min 1/2 x^T p x + q^T x s.t. g x <= h, a x = b, lb <= x <= ub; the answer, or None when daqp
    finds none. It hands daqp the very arrays qpsolvers' daqp interface builds (the bounds first,
    then the inequalities, then the equalities, sense 5), without qpsolvers' problem object and
    checks, which cost a third of the call on this 7- or 13-variable QP solved every tick of a
    timing recovery (about 17 of 60 us here); ``tests/test_fast_paths.py`` holds it to
    ``qpsolvers.solve_qp`` on drawn problems. Every input is a float64 array of the right shape
    (``g`` and ``h`` None together: no inequalities).
    """
    import daqp  # imported here: only timing runs need it

    n_bounds, n_ineq, n_eq = ub.size, 0 if g is None else g.shape[0], a.shape[0]
    total = n_bounds + n_ineq + n_eq
    upper = np.empty(total)
    lower = np.full(total, -1e30)
    upper[:n_bounds] = ub
    lower[:n_bounds] = lb
    upper[n_bounds + n_ineq :] = b
    rows = a
    if n_ineq:
        upper[n_bounds : n_bounds + n_ineq] = h
        rows = np.empty((n_ineq + n_eq, q.size))
        rows[:n_ineq] = g
        rows[n_ineq:] = a
    sense = np.zeros(total, dtype=np.intc)
    sense[n_bounds + n_ineq :] = 5
    x, _, exitflag, _ = daqp.solve(p, q, rows, upper, lower, sense, primal_start=None)
    return x if exitflag > 0 else None


def _turned(rotation: NDArray[np.float64] | None, v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v if rotation is None else rotation @ v


def _reach_box(
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    origin: NDArray[np.float64],
    yaw: float,
    n: int,
    col: int,
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], list[NDArray[np.float64]], list[NDArray[np.float64]]
]:
    """lower <= R(yaw)^T (x - origin) <= upper for the pair x = qp[col:col + 2]: as bounds on x
    when the box is not turned, else as 4 rows G x <= h (and free bounds). Returns (lb, ub,
    [G], [h]) with the lists empty when bounds do."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if yaw == 0.0:
        return origin + lower, origin + upper, [], []
    r_t = rotation_2d(yaw).T
    g = np.zeros((4, n))
    g[:2, col : col + 2], g[2:, col : col + 2] = r_t, -r_t
    at_origin = r_t @ origin
    h = np.concatenate([upper + at_origin, -(lower + at_origin)])
    return np.full(2, -_BIG), np.full(2, _BIG), [g], [h]


class _Qp:
    """The QP's matrices: what every next-step length shares, built once; ``solve`` adds the
    rest for one length and solves."""

    def __init__(self, pr: StepTimingProblem, weights: StepTimingWeights) -> None:
        self.pr = pr
        w = pr.omega
        self.tau_nom = tau_nom = math.exp(w * pr.time_left_nominal)
        self.tau_lo, self.tau_hi = math.exp(w * pr.time_left_min), math.exp(w * pr.time_left_max)
        self.p = p = np.asarray(pr.zmp, dtype=float)
        self.rel = rel = np.asarray(pr.dcm, dtype=float) - p  # xi - p
        self.b_nom = b_nom = np.asarray(pr.offset_nominal, dtype=float)
        # x = (u_x, u_y, tau, s_x, s_y, delta_x, delta_y), b = b_nom + delta + s; with a next
        # step also (d2_x, d2_y, s2_x, s2_y, delta2_x, delta2_y), b2 = b2_nom + delta2 + s2
        nxt = pr.next_step
        self.n = n = 7 if nxt is None else 13
        self.nominal = np.zeros(n)
        self.nominal[:3] = [*pr.landing_nominal, tau_nom]
        w_s, w_d = weights.offset, weights.offset * _FREE_WEIGHT
        diag = np.full(n, w_d)
        diag[:3] = [weights.landing, weights.landing, weights.timing / tau_nom**2]
        # b's cost: sagittal always on this step's offset; lateral on the next step's when
        # there is one (module docstring), this one's then free
        diag[3:5] = w_s
        if nxt is not None:
            diag[4] = w_d
        # u + delta + s - (xi - p) tau = p - b_nom
        self.eq_a = np.zeros((2 if nxt is None else 4, n))
        # s and delta are in the walk's frame (the stance foot's, reach_yaw): b = b_nom + R (delta
        # + s), so the sagittal and lateral costs and margins are the walk's, however it turns
        self.turn = turn = None if pr.reach_yaw == 0.0 else rotation_2d(pr.reach_yaw)
        self.eq_a[:2, :3] = [[1.0, 0.0, -rel[0]], [0.0, 1.0, -rel[1]]]
        self.eq_a[:2, 3:5] = self.eq_a[:2, 5:7] = _EYE2 if turn is None else turn
        # b2's s2 and delta2: in the frame of the foot that lands now
        self.turn2 = None if nxt is None or nxt.yaw == 0.0 else rotation_2d(nxt.yaw)
        self.eq_b = [*(p - b_nom)]
        m = pr.margin
        origin = np.zeros(2) if pr.reach_origin is None else np.asarray(pr.reach_origin, float)
        u_lo, u_hi, reach_g, reach_h = _reach_box(
            pr.landing_lower, pr.landing_upper, origin, pr.reach_yaw, n, 0
        )
        lower = np.array([*u_lo, self.tau_lo, -_BIG, -_BIG, -m, -m])
        upper = np.array([*u_hi, self.tau_hi, _BIG, _BIG, m, m])
        if nxt is not None:
            diag[7:9] = weights.landing
            diag[10] = w_s  # b2_y; b2_x is free
            self.u_nom = u_nom = np.asarray(pr.landing_nominal, dtype=float)
            self.u2_nom = u2_nom = np.asarray(nxt.landing_nominal, dtype=float)
            # b2_nom: where the model takes the nominal step (u_nom, xi_td = u_nom + b_nom)
            # with the next step at its nominal length
            c_u, c_tau, c_p = nxt.dcm_map(w, nxt.single_support)
            self.b2_nom = c_u * u_nom + c_tau * (u_nom + b_nom) + c_p * p - u2_nom
            d2_lo, d2_hi, g2, h2 = _reach_box(nxt.lower, nxt.upper, np.zeros(2), nxt.yaw, n, 7)
            lower = np.concatenate([lower, d2_lo, [-_BIG, -_BIG, -m, -m]])
            upper = np.concatenate([upper, d2_hi, [_BIG, _BIG, m, m]])
            reach_g, reach_h = reach_g + g2, reach_h + h2
        self.diag, self.lower, self.upper = diag, lower, upper
        # P and q of the cost, the same for every next-step length ``solve`` is called with
        self.cost = (np.diag(diag), -diag * self.nominal)
        self.g, self.h = self._speed_rows()
        if reach_g:  # turned reach boxes, before the next swing's speed rows (solve's last 8)
            self.g = np.vstack([g for g in (self.g, *reach_g) if g is not None])
            self.h = np.concatenate([h for h in (self.h, *reach_h) if h is not None])
        self.next_speed: float | None = None
        if math.isfinite(pr.max_speed) and nxt is not None and nxt.swing_from is not None:
            # the next swing: |d . (u2 - f2)| <= v h S with u2 = u2_nom + (u - u_nom) + d2, as
            # 8 rows whose right side is this base plus next_speed S (solve adds it); the speed
            # allowed is at least what its nominal step asks (as for this one)
            f2 = np.asarray(nxt.swing_from, dtype=float)
            need = float(np.abs(_DIRECTIONS @ (u2_nom - f2)).max())
            speed = max(pr.max_speed, need / (pr.travel_fraction * nxt.single_support))
            self.next_speed = speed * (1.0 + 1e-9) * pr.travel_fraction
            rows = np.zeros((_SIGNED.shape[0], n))
            rows[:, 0:2] = rows[:, 7:9] = _SIGNED
            self.g = np.vstack([self.g, rows])
            self.h = np.concatenate([self.h, -_SIGNED @ (u2_nom - u_nom - f2)])

    def _speed_rows(self) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """This swing's mean speed: |d . (u - f)| <= v h T_chord(tau), T_chord = min_j (a_j + k_j
        tau), per chord j, direction d and sign: sign d.u - c k_j tau <= sign d.f + c a_j."""
        pr = self.pr
        if not math.isfinite(pr.max_speed):
            return None, None
        speed = pr.max_speed
        f = np.asarray(pr.swing_foot, dtype=float)
        a, k = pr.chords()  # once: chord_time(tau) is the same min(a + k tau)
        if pr.current_landing is not None and pr.current_time_left is not None:
            tau_now = min(max(math.exp(pr.omega * pr.current_time_left), self.tau_lo), self.tau_hi)
            travel = pr.travel_fraction * float((a + k * tau_now).min())
            need = float(np.abs(_DIRECTIONS @ (np.asarray(pr.current_landing) - f)).max())
            if need > 0.0:
                # what the current plan asks, a hair more so that rounding keeps it feasible
                speed = max(speed, need / travel * (1.0 + 1e-9))
        c = speed * pr.travel_fraction
        d_f = np.repeat([float(d @ f) for d in _DIRECTIONS], 2) * _SIGNS_TILED
        rows = _SIGNED.shape[0]
        g = np.zeros((a.size * rows, self.n))
        g[:, :2] = _signed_tiled(a.size)
        g[:, 2] = np.repeat(-c * k, rows)
        return g, (d_f[None, :] + c * a[:, None]).ravel()

    def solve(self, next_single_support: float | None) -> tuple[StepTimingSolution, float] | None:
        """The QP with the next step (if any) held at ``next_single_support``: answer and cost."""
        pr, nxt = self.pr, self.pr.next_step
        eq_a, eq_b, g, h = self.eq_a, self.eq_b, self.g, self.h
        if nxt is not None:
            eq_a, eq_b = eq_a.copy(), list(eq_b)
            p, u_nom, u2_nom = self.p, self.u_nom, self.u2_nom
            # b2 = c_u u + c_tau (p + (xi - p) tau) + c_p p - u2_nom - (u - u_nom) - d2
            #    = b2_nom + delta2 + s2
            c_u, c_tau, c_p = nxt.dcm_map(pr.omega, next_single_support)
            turn2 = _EYE2 if self.turn2 is None else self.turn2
            for i in range(2):
                row = eq_a[2 + i]
                row[i] = c_u - 1.0
                row[2] = c_tau * self.rel[i]
                row[7 + i] = -1.0
                row[9:11] = row[11:13] = -turn2[i]
                eq_b.append(self.b2_nom[i] + u2_nom[i] - u_nom[i] - (c_tau + c_p) * p[i])
            if self.next_speed is not None:
                # the next swing's rows (the last 8 of g): only their reach depends on S
                h = h.copy()
                h[-_SIGNED.shape[0] :] += self.next_speed * next_single_support
        diag, nominal = self.diag, self.nominal
        x = solve_qp(*self.cost, g, h, eq_a, np.array(eq_b), self.lower, self.upper)
        if x is None or not np.isfinite(x).all():
            return None
        cost = float(diag @ (x - nominal) ** 2)
        tau = float(min(max(x[2], self.tau_lo), self.tau_hi))
        landing = x[:2].copy()
        offset = self.b_nom + _turned(self.turn, x[3:5] + x[5:7])
        time_left = math.log(tau) / pr.omega
        if nxt is None:
            return StepTimingSolution(landing, tau, offset, time_left, landing + offset), cost
        solution = StepTimingSolution(
            landing,
            tau,
            offset,
            time_left,
            landing + offset,
            next_landing=self.u2_nom + (landing - self.u_nom) + x[7:9],
            next_offset=self.b2_nom + _turned(self.turn2, x[9:11] + x[11:13]),
            next_single_support=next_single_support,
        )
        return solution, cost

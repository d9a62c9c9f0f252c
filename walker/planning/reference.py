"""The reference planner: footsteps -> ZMP (eq. 4) -> COM (eq. 5) -> DCM (eq. 2) + swing splines.

A plan covers a window of phases, from ``first_phase`` to ``last_phase``, sampled at the control
rate. The controller re-plans a short window (the current phase and a few ahead) at every phase
start and after every footstep adjustment, so re-planning costs the same however long the walk is;
a window that covers the whole walk is used for figures and tests. The controller's plans are lazy:
the boundary values of the whole window are solved at once, but the trajectories are sampled in
pieces (16 rows, 16 more, then the rest of the phase) when a row is first read (``Plan.ensure``). Recovering from a push with step
timing, the controller re-plans every 2-3 ticks and reads one or two rows of each plan, so
sampling every row of the four phases would take about half of such a run's time.

COM boundary values. The paper puts the COM at the midpoint between successive supports at every
step boundary (``com_boundary = "midpoint"``). That makes the COM velocity, hence the DCM,
jump where the step pattern changes (at the first and last steps, about 9 mm for SL 0.2 m, SD 1 s).
``"continuous"`` (the default) instead chooses the boundary values so the COM velocity, and so the
DCM, is continuous across every boundary, with the COM on the first support at the start and the
DCM on the final support at the end (so the DCM is already at rest when the standing tail begins).
In steady walking those boundary values converge to the midpoints (by a factor exp(-omega SD) per
step), so both modes coincide there.
"""

from __future__ import annotations

import math
import struct
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from walker.copies import copy_with_views
from walker.linalg import solve
from walker.planning.com import ComPhase, solve_com_phase, velocity_responses
from walker.planning.dcm import dcm_from_com
from walker.planning.footsteps import LEFT, RIGHT, FootstepPlan
from walker.planning.swing import SwingPath, smooth_step, swing_yaw
from walker.planning.zmp import zmp_segments

__all__ = ["ReferencePlanner", "Plan", "SwingState", "BLOCK_OFFSETS", "COM_BOUNDARY_MODES"]

COM_BOUNDARY_MODES = ("continuous", "midpoint")

# How many results of each kind a planner remembers: a re-plan window spans a few phases, and the
# next window shares all but one of them.
_MEMO_SIZE = 16
# A lazy plan samples this many rows (at most, within one phase) when a row of them is asked for.
# In a push recovery the controller re-plans every 2-3 ticks and reads one or two rows of each
# plan; an eager plan samples four phases (800 rows at SD 1 s). Further into a phase, the third
# piece is the rest of it: a plan read that far is followed on to the phase's end (the next
# re-plan), and a piece costs about as much to sample however many rows it has (some 55 us, and
# 0.16 us a row).
_FILL_ROWS = 16
# A plan's float arrays, each a C-contiguous view of one block (``Plan.block``), and where each
# starts in it as floats per row: row r, column c of a (n, w) array is the block's
# ``n * offset + w * r + c`` (``state``'s (n, 2, 2) rows are 4 wide)
BLOCK_OFFSETS = {
    "zmp": 0, "com": 2, "com_velocity": 4, "dcm": 6, "left_foot": 8, "right_foot": 11,
    "left_foot_velocity": 14, "right_foot_velocity": 17, "left_yaw": 20, "right_yaw": 21,
    "base_yaw": 22, "state": 23,
}  # fmt: skip
_BLOCK_WIDTHS = {"left_foot": 3, "right_foot": 3, "left_foot_velocity": 3,
                 "right_foot_velocity": 3, "left_yaw": 0, "right_yaw": 0, "base_yaw": 0}  # fmt: skip
# The floats a plan holds per row: zmp, com, com_velocity, dcm (2 each), the feet and their
# velocities (3 each), three headings, state (4)
_PLAN_FLOATS = 4 * 2 + 4 * 3 + 3 + 4


def _phase_pieces(start: int, stop: int, phase: int, size: int) -> list[tuple[int, int, int]]:
    """Rows ``start:stop`` of ``phase`` in pieces (first row, row past the last, phase): two of
    ``size`` rows, then the rest."""
    pieces, r = [], start
    while r < stop:
        end = min(r + size, stop) if len(pieces) < 2 else stop
        pieces.append((r, end, phase))
        r = end
    return pieces


def _smooth_turn(time, t0: float, duration: float, start: float, end: float) -> NDArray[np.float64]:
    """From ``start`` at ``t0`` to ``end`` ``duration`` later with h(s) = 3 s^2 - 2 s^3 [rad]."""
    s = np.clip((np.asarray(time) - t0) / duration, 0.0, 1.0)
    return start + (end - start) * smooth_step(s)


def _exact_key(*parts: object) -> tuple:
    """A dict key for exact inputs: any two that differ in one bit (0.0 and -0.0 too) differ."""
    key = []
    for part in parts:
        if part is None:
            key.append(None)
        elif isinstance(part, np.ndarray):
            key.append((part.shape, part.dtype.str, part.tobytes()))
        else:
            key.append((type(part).__name__, float(part).hex()))
    return tuple(key)


_PACK_3 = struct.Struct("<3d").pack
_PACK_2 = struct.Struct("<2d").pack


def _phase_key(t0: float, duration: float, omega: float, segments) -> bytes:
    """``_exact_key`` of a phase's times and ZMP segments (each (a, b, p_a, p_b), the points
    float64 (2,)), as one string of their bits: what ``ComBoundaries`` remembers a phase by."""
    parts = [_PACK_3(t0, duration, omega)]
    for a, b, pa, pb in segments:
        parts += (_PACK_2(a, b), pa.tobytes(), pb.tobytes())
    return b"".join(parts)


def _read_only(arrays: tuple[NDArray, ...]) -> tuple[NDArray, ...]:
    for a in arrays:
        a.setflags(write=False)  # a remembered result is shared: nobody may change it
    return arrays


class _Memo:
    """The last ``size`` results of a pure function, by exact input (see ``_exact_key``).

    A deep copy (a forked walk's planner) shares it: what it remembers is the same for every
    copy, bit for bit, and its results are never written (arrays read-only).
    """

    def __init__(self, size: int = _MEMO_SIZE) -> None:
        self._size = size
        self._results: dict[tuple, object] = {}

    def __deepcopy__(self, memo: dict) -> _Memo:
        return self

    def get(self, key: tuple, compute):
        if key in self._results:
            return self._results[key]
        result = compute()
        if len(self._results) >= self._size:
            del self._results[next(iter(self._results))]  # the oldest
        self._results[key] = result
        return result


@dataclass(frozen=True)
class SwingState:
    """Where the swing foot reference is when a swing is re-planned mid-air."""

    time: float  # [s]
    position: NDArray[np.float64]  # [m], (3,)
    velocity: NDArray[np.float64]  # [m/s], (3,)
    # re-plan the height from here too, and travel within a fraction of the time left (the
    # landing time may have moved: see swing_trajectory's start_vertical)
    from_state: bool = False


@dataclass
class Plan:
    """Reference trajectories of a window of phases, sampled at the control rate.

    Row i of every array is tick ``first_tick + i`` (time ``(first_tick + i) * dt``).
    Phase index ``footsteps.phases`` (N+2) is the final standing tail of ``settle_time``.
    A lazy plan (``ReferencePlanner.plan(lazy=True)``) has ``time``, ``phase``, ``boundaries``
    and ``com_phases`` whole; its other rows are NaN (``swing_side`` 0) until ``ensure`` samples
    them, bit for bit as an eager plan does.
    """

    dt: float
    first_tick: int
    first_phase: int
    last_phase: int
    footsteps: FootstepPlan
    time: NDArray[np.float64]
    phase: NDArray[np.int64]
    zmp: NDArray[np.float64]
    com: NDArray[np.float64]
    com_velocity: NDArray[np.float64]
    dcm: NDArray[np.float64]
    left_foot: NDArray[np.float64]  # sole centre [m], (n, 3)
    right_foot: NDArray[np.float64]
    left_foot_velocity: NDArray[np.float64]  # [m/s], (n, 3)
    right_foot_velocity: NDArray[np.float64]
    swing_side: NDArray[np.int64]  # LEFT, RIGHT, or 0 when both feet are on the ground
    boundaries: NDArray[np.float64]  # COM at the start of each phase and at the end, (n+1, 2)
    left_yaw: NDArray[np.float64]  # sole heading [rad], (n,)
    right_yaw: NDArray[np.float64]
    base_yaw: NDArray[np.float64]  # base (pelvis and torso) heading [rad], (n,): see ``heading``
    com_phases: list[ComPhase] = field(repr=False, default_factory=list)
    # (tick, plane, [COM, DCM]): the desired state, as the controller compares it with its estimate
    state: NDArray[np.float64] | None = field(repr=False, default=None)
    # what samples the rows of a lazy plan not sampled yet (None once every row is)
    _filler: _Filler | None = field(repr=False, default=None, compare=False)
    # rows [first, end) known sampled: the piece the last ``ensure`` sampled (a tick's rows are
    # consecutive, so most calls end at this test)
    _sampled_rows: tuple[int, int] = field(repr=False, default=(0, 0), compare=False)

    def ensure(self, row: int) -> None:
        """Sample row ``row`` (and the rows about it) if this lazy plan has not yet."""
        first, end = self._sampled_rows
        if first <= row < end:
            return
        if self._filler is not None:
            self._sampled_rows = self._filler.ensure(row)

    def __deepcopy__(self, memo: dict) -> Plan:
        """A copy whose float row arrays are views of one block again, as this plan's are (a
        deep copy of a view is an array of its own)."""
        block = self.block()
        views = () if block is None else [getattr(self, name) for name in BLOCK_OFFSETS]
        return copy_with_views(self, memo, block, views)

    def sampled_span(self) -> tuple[int, int]:
        """Rows [first, end) known sampled: the piece the last ``ensure`` sampled, or every row
        once all are."""
        return (0, self.time.size) if self._filler is None else self._sampled_rows

    def block(self) -> NDArray[np.float64] | None:
        """The one array the plan's float row arrays are views of, each at its
        ``BLOCK_OFFSETS`` (as ``ReferencePlanner.plan`` makes them), or None if they are not."""
        n = self.time.size
        block = self.zmp.base
        if block is None or block.ndim != 1 or block.size != n * _PLAN_FLOATS:
            return None
        address = block.__array_interface__["data"][0]
        for name, offset in BLOCK_OFFSETS.items():
            a = getattr(self, name)
            if (
                a.base is not block
                or not a.flags.c_contiguous
                or a.shape != _block_shape(name, n)
                or a.__array_interface__["data"][0] != address + 8 * n * offset
            ):
                return None
        return block

    def com_at(self, row: int) -> NDArray[np.float64]:
        """The COM of row ``row`` [m], (2,), a new array: the sampled row, or, in a phase's row
        not sampled yet, its phase's COM at that time alone (the same floats: a phase is
        evaluated entry by entry), without sampling the rows about it (a re-plan starts from
        the COM at the phase start, a row the plan it replaces seldom read)."""
        filler = self._filler
        k = self.phase.item(row)
        if filler is None or filler.sampled(row) or k > self.last_phase:
            self.ensure(row)
            return self.com[row].copy()
        phase = self.com_phases[k - self.first_phase]
        return phase.evaluate(self.time[row : row + 1])[1][0]

    def complete(self) -> Plan:
        """Sample every row not sampled yet; returns the plan."""
        filler = self._filler
        if filler is not None:
            filler.fill_all()
        return self

    @property
    def heading(self) -> NDArray[np.float64]:
        """The base heading the plan asks for [rad], (n,) (``base_yaw``).

        In each step it moves from the mean of the soles' headings at the step's start to their
        mean at its end with the smooth step h(s) = 3 s^2 - 2 s^3 over the whole step (single
        and double support), not with the swing foot: the base is most of the body's yaw
        inertia, and turning it in the swing's 80 % of single support asks the stance sole for
        up to three times the yaw moment. A hip then yaws through up to nearly the whole angle
        between the feet, so each step's turn is blended back toward the soles' mean (one blend
        a step, ``ReferencePlanner._base_blend``) as far as keeps both soles within
        ``base_yaw_range`` of it. Standing, and in a step that does not turn, it is the soles'
        mean heading exactly.
        """
        return self.base_yaw

    @property
    def last_tick(self) -> int:
        """One past the last tick covered."""
        return self.first_tick + self.time.size

    def row(self, tick: int) -> int:
        return tick - self.first_tick


def _block_shape(name: str, n_ticks: int) -> tuple[int, ...]:
    """The shape of the plan's array ``name`` (a ``BLOCK_OFFSETS`` key) for ``n_ticks`` rows."""
    if name == "state":
        return (n_ticks, 2, 2)
    width = _BLOCK_WIDTHS.get(name, 2)
    return (n_ticks, width) if width else (n_ticks,)


def _unsampled_rows(n_ticks: int, boundaries: NDArray[np.float64]) -> list:
    """``Plan``'s arrays from ``zmp`` to ``base_yaw`` and ``state`` for ``n_ticks`` rows, not
    sampled yet: the float ones NaN, each a C-contiguous view of one block at its
    ``BLOCK_OFFSETS`` (one allocation, not twelve), ``swing_side`` zeros; ``boundaries`` in its
    place, ``com_phases`` an empty list."""
    block = np.full(n_ticks * _PLAN_FLOATS, np.nan)
    views = {}
    for name, offset in BLOCK_OFFSETS.items():
        shape = _block_shape(name, n_ticks)
        start = n_ticks * offset
        views[name] = block[start : start + math.prod(shape)].reshape(shape)
    floats = [views[name] for name in list(BLOCK_OFFSETS)[:8]]
    yaws = [views[name] for name in ("left_yaw", "right_yaw", "base_yaw")]
    side = np.zeros(n_ticks, dtype=np.int64)
    return [*floats, side, boundaries, *yaws, [], views["state"]]


class _Filler:
    """Samples a lazy plan's rows piece by piece, as they are asked for."""

    def __init__(self, planner, plan: Plan, starts, pieces: list[tuple], swing_start) -> None:
        self._planner = planner
        self._plan = plan
        self._starts = starts
        self._pieces = pieces
        self._piece_starts = [p[0] for p in pieces]
        self._done = [False] * len(pieces)
        self._left = len(pieces)
        self._swing_start = swing_start
        self._paths: dict[int, SwingPath] = {}
        self._constants: dict[int, tuple] = {}

    def _path(self, k: int, t0: float, t_land: float) -> SwingPath:
        path = self._paths.get(k)
        if path is None:
            start = self._swing_start if k == self._plan.first_phase else None
            path = self._planner._swing_path(self._plan.footsteps, k, start, t0, t_land)
            self._paths[k] = path
        return path

    def _phase_constants(self, k: int) -> tuple:
        """What every piece of phase ``k`` writes the same (``ReferencePlanner._phase_constants``)."""
        constants = self._constants.get(k)
        if constants is None:
            constants = self._planner._phase_constants(self._plan.footsteps, k, self._starts)
            self._constants[k] = constants
        return constants

    def fill(self, i: int) -> None:
        if self._done[i]:
            return
        piece = self._pieces[i]
        planner, plan = self._planner, self._plan
        if piece[2] < plan.footsteps.phases:
            constants = self._phase_constants(piece[2])
        else:
            constants = None  # the standing tail
        planner._fill(plan, self._starts, piece, self._path, constants)
        self._done[i] = True
        self._left -= 1
        if not self._left:
            self._plan._filler = None

    def ensure(self, row: int) -> tuple[int, int]:
        """Sample the piece of row ``row``; returns its rows [first, end) ((0, 0) for a row
        before the first piece)."""
        i = bisect_right(self._piece_starts, row) - 1
        self.fill(i)
        if i < 0:
            return 0, 0
        first, end, _ = self._pieces[i]
        return first, end

    def sampled(self, row: int) -> bool:
        """Whether row ``row`` has been sampled."""
        return self._done[bisect_right(self._piece_starts, row) - 1]

    def fill_all(self) -> None:
        for i in range(len(self._pieces)):
            self.fill(i)


class ComBoundaries:
    """The COM at the phase boundaries of a plan's window (``com_boundary``: "continuous" or
    "midpoint", see the module docstring). Its state: the phases' boundary-value responses,
    remembered while their footsteps and times are bit for bit the same (consecutive re-plan
    windows overlap)."""

    def __init__(self, planner: ReferencePlanner) -> None:
        self.planner = planner
        self._memo = _Memo()

    def solve(
        self,
        footsteps: FootstepPlan,
        first: int,
        last: int,
        com_start: NDArray[np.float64] | None,
        starts: NDArray[np.int64],
        sup: list[NDArray[np.float64]] | None = None,
        segments: list | None = None,
        times: list | None = None,
    ) -> NDArray[np.float64]:
        """COM at the start of phases first..last and at the end of ``last``, shape (n+1, 2).

        ``sup`` (the supports of phases first..last+1), ``segments`` (the ZMP segments of
        phases first..last) and ``times`` (their ``ReferencePlanner._times``), if given, are
        ``footsteps``' and ``starts``' (the caller has them already).
        """
        final = footsteps.phases - 1
        n = last - first + 1
        planner = self.planner
        w = planner.omega
        if sup is None:
            sup = [footsteps.support(k) for k in range(first, last + 2)]
        if planner.com_boundary == "midpoint":
            b = np.empty((n + 1, 2))
            b[0] = sup[0] if first == 0 else 0.5 * (footsteps.support(first - 1) + sup[0])
            for j in range(1, n + 1):
                b[j] = 0.5 * (sup[j - 1] + sup[j])
            if last == final:
                b[n] = sup[n - 1]
            if com_start is not None:
                b[0] = com_start
            return b
        # Continuous: COM velocity at each phase end/start is affine in its two boundary values:
        # v = c + d0 * x0 + d1 * xf (see _velocity_response).
        vs, ve = [], []
        for k in range(first, last + 1):
            t0, ssd, sd = planner._times(k, starts) if times is None else times[k - first]
            if segments is None:
                segs = planner._segments(footsteps, k, ssd)
            else:
                segs = segments[k - first]
            key = _phase_key(t0, sd, w, segs)
            start, end = self._memo.get(
                key, lambda segs=segs, t0=t0, sd=sd: self._velocity_response(segs, t0, sd)
            )
            vs.append(start)
            ve.append(end)
        a = np.zeros((n + 1, n + 1, 2))
        r = np.zeros((n + 1, 2))
        # The DCM is fixed by the future ZMP alone (it is solved backwards from the end), so the
        # start condition is on the COM: the walk's first support, or the previous plan's value.
        a[0, 0] = 1.0
        r[0] = sup[0] if com_start is None else com_start
        for j in range(1, n):  # v_end(j-1) = v_start(j)
            ce, e0, e1 = ve[j - 1]
            cs, s0, s1 = vs[j]
            a[j, j - 1] = e0
            a[j, j] = e1 - s0
            a[j, j + 1] = -s1
            r[j] = cs - ce
        if last == final:  # zeta(t_end) = final support
            c, d0, d1 = ve[n - 1]
            a[n, n - 1] = d0 / w
            a[n, n] = 1.0 + d1 / w
            r[n] = sup[n - 1] - c / w
        else:  # beyond the window: the steady-state (midpoint) value
            a[n, n] = 1.0
            r[n] = 0.5 * (sup[n - 1] + sup[n])
        # both planes' systems in one gufunc call (a LAPACK solve each, as two calls would make)
        x = solve(a.transpose(2, 0, 1), r.T[:, :, None])
        if x[1, 0, 0] != x[1, 0, 0]:  # the second plane's failed (solve tests the first's)
            np.linalg.solve(a[:, :, 1], r[:, 1])  # raises LinAlgError("Singular matrix")
        return np.ascontiguousarray(x[:, :, 0].T)

    def _velocity_response(self, segs, t0: float, duration: float):
        """COM velocity at the start and end of a phase as c + d0 * x0 + d1 * xf, by superposition.

        Returns ((c, d0, d1) at the start, (c, d0, d1) at the end), each per plane.
        """
        zero, one = np.zeros(2), np.ones(2)
        tf = t0 + duration
        maps = velocity_responses(
            t0,
            segs,
            [(zero, zero), (one, zero), (zero, one)],
            self.planner.omega,
            np.array([t0, tf - 1e-12]),
        )
        c = maps[0]
        d0 = maps[1] - c
        d1 = maps[2] - c
        return (c[0], d0[0], d1[0]), (c[1], d0[1], d1[1])


class BaseHeading:
    """The base's heading (``Plan.heading``): the soles' mean, blended toward a smooth turn over
    each step as far as the hips' yaw range (``base_yaw_range``) allows. Its state: each
    phase's blend, remembered by its exact inputs."""

    def __init__(self, planner: ReferencePlanner) -> None:
        self.planner = planner
        self._memo = _Memo()

    @staticmethod
    def turn(fs: FootstepPlan, k: int) -> tuple[float, float] | None:
        """The soles' mean heading at the start and at the end of step ``k`` [rad], or None
        where the base follows the mean alone (not a step, or a step that does not turn)."""
        if not 1 <= k <= fs.steps:
            return None
        start = 0.5 * (fs.yaw_at_phase_start(k, LEFT) + fs.yaw_at_phase_start(k, RIGHT))
        end = 0.5 * (fs.yaw_at_phase_start(k + 1, LEFT) + fs.yaw_at_phase_start(k + 1, RIGHT))
        return None if start == end else (start, end)

    def fill(self, plan: Plan, k: int, starts: NDArray[np.int64], rows: slice, turn=False) -> None:
        """The base heading in phase ``k`` (see ``Plan.heading``), once its soles' are filled
        (``turn``: the phase's ``turn``, if the caller has it)."""
        fs = plan.footsteps
        mean = 0.5 * (plan.left_yaw[rows] + plan.right_yaw[rows])
        if turn is False:
            turn = self.turn(fs, k)
        if turn is None:  # not a step, or no turn in it (a straight walk): the mean, to the bit
            plan.base_yaw[rows] = mean
            return
        start, end = turn
        t0, ssd, duration = self.planner._times(k, starts)
        blend = self._phase_blend(fs, k, t0, ssd, duration)
        plan.base_yaw[rows] = mean + blend * (
            _smooth_turn(plan.time[rows], t0, duration, start, end) - mean
        )

    def _phase_blend(self, fs, k, t0, ssd, duration) -> float:
        """How far (0-1) phase ``k``'s base heading goes from the soles' mean to the smooth turn
        over the whole step: all the way unless that would turn a hip more than
        ``base_yaw_range`` from its sole at some tick of the phase (one number per phase, so
        the heading stays smooth; the mean itself turns each hip half the soles' angle, which
        the gait checks keep within the hips' range)."""
        if self.planner.base_yaw_range is None:
            return 1.0
        side = int(fs.swing_side[k - 1])
        yaws = (fs.yaw_at_phase_start(k, -side), fs.yaw_at_phase_start(k, side))
        land = float(fs.landing_yaws[k - 1])
        key = _exact_key(t0, ssd, duration, *yaws, land)
        return self._memo.get(key, lambda: self._blend(t0, ssd, duration, *yaws, land))

    def _blend(self, t0, ssd, duration, stance, lift, land) -> float:
        dt = self.planner.dt
        time = t0 + dt * np.arange(int(round(duration / dt)) + 1)
        swing, _ = swing_yaw(time, t0, t0 + ssd, lift, land)
        mean = 0.5 * (swing + stance)
        turn = _smooth_turn(time, t0, duration, 0.5 * (lift + stance), 0.5 * (land + stance))
        d = turn - mean
        moving = np.abs(d) > 1e-12
        if not moving.any():
            return 1.0
        r = self.planner.base_yaw_range
        blend = 1.0
        for foot in (swing, stance):
            gap = (foot - mean)[moving]  # the hip's yaw at the mean heading; then gap - blend d
            limit = np.where(d[moving] > 0, gap + r, gap - r) / d[moving]
            blend = min(blend, float(limit.min()))
        return max(blend, 0.0)


class ReferencePlanner:
    """Plans reference trajectories for a gait; the same object serves every re-plan."""

    def __init__(
        self,
        omega: float,
        step_duration: float,
        double_support_duration: float,
        step_height: float,
        control_dt: float,
        settle_time: float,
        com_boundary: str = "continuous",
        base_yaw_range: float | None = None,
    ) -> None:
        """
        Args:
            omega: LIPM natural frequency sqrt(g / z) assumed by the planner [1/s].
            step_duration: SD = SSD + DSD [s], a whole number of control periods.
            double_support_duration: DSD [s] (0 in the paper).
            step_height: swing-foot apex height [m].
            control_dt: control period [s].
            settle_time: standing time after the final phase [s].
            com_boundary: "continuous" or "midpoint" (see the module docstring).
            base_yaw_range: the base heading stays within this of each sole's heading [rad]
                (how far the hips may turn); None: not bounded.
        """
        if com_boundary not in COM_BOUNDARY_MODES:
            raise ValueError(f"com_boundary must be one of {COM_BOUNDARY_MODES}")
        self.omega = omega
        self.step_duration = step_duration
        self.double_support_duration = double_support_duration
        self.single_support_duration = step_duration - double_support_duration
        self.step_height = step_height
        self.dt = control_dt
        self.ticks_per_phase = int(round(step_duration / control_dt))
        self.settle_ticks = int(round(settle_time / control_dt))
        self.com_boundary = com_boundary
        self.base_yaw_range = base_yaw_range
        # Consecutive re-plan windows overlap: a phase's swing trajectory and its boundary-value
        # responses depend only on its footsteps and times, so they are computed once and reused
        # while those are bit-for-bit the same.
        self._swing_memo = _Memo()
        self._com_boundaries = ComBoundaries(self)
        self._heading = BaseHeading(self)

    def total_ticks(self, footsteps: FootstepPlan, extra_ticks: NDArray | None = None) -> int:
        return int(self.phase_starts(footsteps, extra_ticks)[-1]) + self.settle_ticks

    def phase_start_time(self, phase: int) -> float:
        return phase * self.step_duration

    def phase_starts(
        self, footsteps: FootstepPlan, extra_ticks: NDArray | None = None
    ) -> NDArray[np.int64]:
        """The first tick of every phase and of the standing tail, shape (phases + 1,).

        ``extra_ticks[k - 1]`` lengthens (or, negative, shortens) the single support of step k
        (step timing adaptation); every later phase starts that much later.
        """
        ticks = np.full(footsteps.phases, self.ticks_per_phase, dtype=np.int64)
        if extra_ticks is not None:
            ticks[1 : footsteps.steps + 1] += extra_ticks
        return np.concatenate([[0], np.cumsum(ticks)])

    def _times(self, phase: int, starts: NDArray[np.int64]) -> tuple[float, float, float]:
        """(start time, single support, duration) of ``phase`` under ``starts`` [s].

        The nominal value plus the shift in whole ticks, so that unshifted phases keep their
        nominal times to the bit.
        """
        tpp = self.ticks_per_phase
        late = int(starts[phase]) - phase * tpp
        longer = int(starts[phase + 1] - starts[phase]) - tpp
        return (
            self.phase_start_time(phase) + late * self.dt,
            self.single_support_duration + longer * self.dt,
            self.step_duration + longer * self.dt,
        )

    def phase_of_tick(self, tick: int, footsteps: FootstepPlan) -> int:
        return min(tick // self.ticks_per_phase, footsteps.phases)

    def _segments(self, footsteps: FootstepPlan, phase: int, single_support: float):
        final = footsteps.phases - 1
        support = footsteps.support(phase)
        nxt = footsteps.support(phase + 1) if phase < final else support
        return zmp_segments(support, nxt, single_support, self.double_support_duration)

    def plan(
        self,
        footsteps: FootstepPlan,
        first_phase: int = 0,
        last_phase: int | None = None,
        com_start: NDArray[np.float64] | None = None,
        swing_start: SwingState | None = None,
        extra_ticks: NDArray | None = None,
        lazy: bool = False,
    ) -> Plan:
        """Plan phases ``first_phase..last_phase`` (default: to the end of the walk).

        Args:
            footsteps: the (possibly adjusted) footsteps.
            first_phase: first phase of the window.
            last_phase: last phase; the final phase also brings the standing tail.
            com_start: COM at the start of ``first_phase`` (keeps a re-plan continuous with the
                previous plan); default: the walk's start condition.
            swing_start: re-plan the swing of ``first_phase`` from this state.
            extra_ticks: ticks added to each step's single support (see ``phase_starts``).
            lazy: sample the trajectories only when asked (``Plan.ensure``): a controller that
                re-plans every few ticks reads a few rows of each plan. The rows are bit for bit
                those of an eager plan; unsampled float rows are NaN.
        """
        final = footsteps.phases - 1
        last = final if last_phase is None else min(last_phase, final)
        first = min(first_phase, last)
        starts = self.phase_starts(footsteps, extra_ticks)
        fs = footsteps.copy()  # the plan's own: the controller moves its footsteps in place
        # the supports of phases first..last+1 and the phases' times and ZMP segments, once
        sup = [fs.support(k) for k in range(first, last + 2)]
        times = [self._times(k, starts) for k in range(first, last + 1)]
        dsd = self.double_support_duration
        segments = [
            zmp_segments(sup[j], sup[j + 1] if first + j < final else sup[j], ssd, dsd)
            for j, (_, ssd, _) in enumerate(times)
        ]  # _segments(fs, k, ssd)
        b = self._com_boundaries.solve(fs, first, last, com_start, starts, sup, segments, times)
        first_tick = int(starts[first])
        n_ticks = int(starts[last + 1]) - first_tick + (self.settle_ticks if last == final else 0)
        ticks = first_tick + np.arange(n_ticks)
        time = ticks * self.dt
        phase = np.minimum(np.searchsorted(starts, ticks, side="right") - 1, final + 1)
        com_phases = []
        pieces = []  # (first row, row past the last, phase): what one fill samples
        size = _FILL_ROWS if lazy else max(n_ticks, 1)  # an eager plan: a phase at a time
        for k in range(first, last + 1):
            j = k - first
            com_phases.append(solve_com_phase(times[j][0], segments[j], b[j], b[j + 1], self.omega))
            rows = (int(starts[k]) - first_tick, int(starts[k + 1]) - first_tick)
            pieces += _phase_pieces(*rows, k, size)
        if last == final and self.settle_ticks:
            tail = int(starts[final + 1]) - first_tick
            pieces += _phase_pieces(tail, n_ticks, final + 1, size)

        plan = Plan(self.dt, first_tick, first, last, fs, time, phase, *_unsampled_rows(n_ticks, b))
        plan.com_phases = com_phases
        plan._filler = _Filler(self, plan, starts, pieces, swing_start)
        return plan if lazy else plan.complete()

    def _phase_constants(self, fs: FootstepPlan, k: int, starts: NDArray[np.int64]) -> tuple:
        """What each row of phase ``k`` (not the tail) starts from: the soles (x, y, 0) and
        headings at the phase start, the phase's (start time, single support) [s] if it is a
        step (else None), and its base turn (``BaseHeading.turn``)."""
        left = np.array([*fs.foot_at_phase_start(k, LEFT).tolist(), 0.0])
        right = np.array([*fs.foot_at_phase_start(k, RIGHT).tolist(), 0.0])
        yaws = (fs.yaw_at_phase_start(k, LEFT), fs.yaw_at_phase_start(k, RIGHT))
        times = self._times(k, starts)[:2] if 1 <= k <= fs.steps else None
        return left, right, yaws, times, self._heading.turn(fs, k)

    def _fill(self, plan: Plan, starts: NDArray[np.int64], piece: tuple, swing, constants) -> None:
        """Sample rows ``piece[0]:piece[1]`` of ``plan``, all in phase ``piece[2]``
        (``constants``: the phase's ``_phase_constants``; None for the standing tail)."""
        r0, r1, k = piece
        fs = plan.footsteps
        final = fs.phases - 1
        rows = slice(r0, r1)
        time = plan.time[rows]
        left, right = plan.left_foot, plan.right_foot
        plan.left_foot_velocity[rows] = 0.0
        plan.right_foot_velocity[rows] = 0.0
        plan.swing_side[rows] = 0
        if k <= final:
            left_start, right_start, (left_yaw, right_yaw), times, turn = constants
            ph = plan.com_phases[k - plan.first_phase]
            plan.zmp[rows], plan.com[rows], plan.com_velocity[rows] = ph.evaluate(time)
            left[rows] = left_start  # (x, y, 0): the sole on the floor where it starts
            right[rows] = right_start
            plan.left_yaw[rows] = left_yaw
            plan.right_yaw[rows] = right_yaw
            if times is not None:
                t0, ssd = times
                self._swing(plan, k, time, rows, swing, t0, t0 + ssd)
                self._swing_yaw(fs, k, time, rows, (plan.left_yaw, plan.right_yaw), t0, ssd)
            self._heading.fill(plan, k, starts, rows, turn)
        else:  # the standing tail
            left[rows] = 0.0
            right[rows] = 0.0
            p = fs.support(final)
            late = int(starts[final + 1]) - (final + 1) * self.ticks_per_phase
            t_tail = self.phase_start_time(final + 1) + late * self.dt
            decay = np.exp(-self.omega * (time - t_tail))[:, None]
            b = plan.boundaries[-1]
            plan.zmp[rows] = p
            plan.com[rows] = p + (b - p) * decay
            plan.com_velocity[rows] = -self.omega * (b - p) * decay
            left[rows, :2] = fs.foot_at_phase_start(final, LEFT)
            right[rows, :2] = fs.foot_at_phase_start(final, RIGHT)
            plan.left_yaw[rows] = fs.yaw_at_phase_start(final, LEFT)
            plan.right_yaw[rows] = fs.yaw_at_phase_start(final, RIGHT)
            plan.base_yaw[rows] = 0.5 * (plan.left_yaw[rows] + plan.right_yaw[rows])
        plan.dcm[rows] = dcm_from_com(plan.com[rows], plan.com_velocity[rows], self.omega)
        plan.state[rows, :, 0] = plan.com[rows]
        plan.state[rows, :, 1] = plan.dcm[rows]

    def _swing_path(self, fs: FootstepPlan, k: int, swing_start, t0: float, t_land: float):
        """The swing of phase ``k`` (remembered by its exact inputs)."""
        side = int(fs.swing_side[k - 1])
        land = fs.landings[k - 1]
        vertical = None
        if swing_start is not None and t0 <= swing_start.time < t_land:
            t_begin, p0, v0 = swing_start.time, swing_start.position[:2], swing_start.velocity[:2]
            if swing_start.from_state:
                vertical = np.array([swing_start.position[2], swing_start.velocity[2]])
        else:
            t_begin, p0, v0 = t0, fs.foot_at_phase_start(k, side), None
        key = _exact_key(t_begin, t_land, np.asarray(p0), land, self.step_height, v0, t0, vertical)
        return self._swing_memo.get(
            key,
            lambda: SwingPath(
                t_begin, t_land, p0, land, self.step_height, v0, t0, start_vertical=vertical
            ),
        )

    def _swing(self, plan: Plan, k: int, time, rows: slice, swing, t0: float, t_land: float):
        """The swing foot of phase ``k`` at ``time`` (rows ``rows``): on its path while airborne,
        then on its landing. The times increase, so the airborne rows are the first ones; the
        path (``swing(k, t0, t_land)``, made only if a row is airborne) is evaluated on those
        alone (each row's value is its own: the same bits as on all of them)."""
        fs = plan.footsteps
        side = int(fs.swing_side[k - 1])
        airborne = int(np.count_nonzero(time < t_land))  # the first rows
        r0, r1 = rows.start, rows.stop
        r_land = r0 + airborne
        target = plan.left_foot if side == LEFT else plan.right_foot
        if airborne:
            target_vel = plan.left_foot_velocity if side == LEFT else plan.right_foot_velocity
            pos, vel = swing(k, t0, t_land)(time[:airborne])
            target[r0:r_land] = pos
            target_vel[r0:r_land] = vel
            plan.swing_side[r0:r_land] = side
        if r_land < r1:
            target[r_land:r1, :2] = fs.landings[k - 1]
            target[r_land:r1, 2] = 0.0

    def _swing_yaw(self, footsteps, k, time, rows, yaws, t0, single_support) -> None:
        """The swing foot's heading in phase ``k`` (starting at ``t0``, its single support as
        retimed): from its lift-off heading to its landing one."""
        side = int(footsteps.swing_side[k - 1])
        start = footsteps.yaw_at_phase_start(k, side)
        land = float(footsteps.landing_yaws[k - 1])
        if start == land:
            return  # already filled with the lift-off heading
        yaw, _ = swing_yaw(time, t0, t0 + single_support, start, land)
        yaws[0 if side == LEFT else 1][rows] = yaw

"""The walking controller: reference plans, Kalman filter, LQR, support clipping, step adjustment.

The same object drives every backend: it sees only measurements (COM and DCM, noisy) and returns
a command (desired ZMP, the COM motion it implies, foot targets). It knows nothing of MuJoCo.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from walker.control.constants import REPLAN_TOLERANCE_M
from walker.control.lipm import GRAVITY, LipmModel, omega_for_height
from walker.control.lqg import LqrGains, RepeatInverse, design_lqr, make_kalman_filter
from walker.control.step_adjustment import (
    landing_offset,
    predict_end_of_step_dcm,
    residual_dcm_error,
)
from walker.control.step_timing import (
    NextStep,
    StepTimingProblem,
    StepTimingWeights,
    solve_step_timing,
)
from walker.control.support import SupportPolygon, foot_corners
from walker.planning import (
    HORIZONTAL_FRACTION,
    LEFT,
    FootstepPlan,
    Plan,
    ReferencePlanner,
    SwingState,
)
from walker.planning.footsteps import rotation_2d

if TYPE_CHECKING:
    from walker.scenario import Scenario

__all__ = ["Measurement", "Command", "WalkingController", "fade_out"]

# the demand's excess over the support polygon when it is inside it (read only)
_NOT_CLIPPED = np.zeros(2)
_NOT_CLIPPED.setflags(write=False)
_NO_SHIFT = np.zeros(2)  # a reference not shifted by a momentum preview (read only)
_NO_SHIFT.setflags(write=False)
# The share of the hips' yaw range the plan's base heading may use against either sole (the
# gait checks keep the soles within the whole range of each other, so the soles' mean, which
# uses half, is always allowed): the rest is the joints' room for tracking.
BASE_YAW_SHARE = 0.9


@dataclass(frozen=True)
class Measurement:
    """What the controller is told each tick (both planes, world frame)."""

    com: NDArray[np.float64]  # measured COM position [m], (2,)
    dcm: NDArray[np.float64]  # measured DCM [m], (2,)
    zmp: NDArray[np.float64] | None = None  # ZMP measured over the last control period [m]
    # ZMP minus CMP from the centroidal angular momentum the LIPM ignores (0 for a LIPM) [m]
    zmp_offset: NDArray[np.float64] | None = None
    # the same offset that the robot's commanded motion will make next (None: no prediction) [m]
    zmp_offset_expected: NDArray[np.float64] | None = None
    # the feet's measured vertical forces (left, right) [N], None where nothing measures them
    foot_force: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Command:
    """What the controller asks of the robot for the next control period."""

    tick: int
    time: float  # [s]
    phase: int
    zmp_reference: NDArray[np.float64]  # planned ZMP [m]
    zmp_demand: NDArray[np.float64]  # reference + LQR output, unconstrained [m]
    zmp_desired: NDArray[np.float64]  # demand kept inside the support polygon [m]
    com_reference: NDArray[np.float64]
    dcm_reference: NDArray[np.float64]
    com_estimate: NDArray[np.float64]
    dcm_estimate: NDArray[np.float64]
    com_desired: NDArray[np.float64]  # COM one control period ahead under zmp_desired [m]
    com_velocity_desired: NDArray[np.float64]  # [m/s]
    left_foot: NDArray[np.float64]  # sole centre target [m], (3,)
    right_foot: NDArray[np.float64]
    swing_side: int  # LEFT, RIGHT or 0
    demand_outside_support: bool
    adjusted: bool  # the footsteps changed this tick
    left_foot_yaw: float = 0.0  # sole heading target [rad], counter-clockwise from world x
    right_foot_yaw: float = 0.0
    heading: float = 0.0  # base heading target (``Plan.heading``) [rad]
    # the DCM reference's shift for the planned motion's own ZMP offset (momentum_preview) [m]
    dcm_preview: NDArray[np.float64] = field(default_factory=lambda: _NO_SHIFT)


def fade_out(error: float, start: float, end: float) -> float:
    """1 up to an ``error`` of ``start``, 0 from ``end`` on, linear between (``start < end``)."""
    return min(1.0, max(0.0, (end - error) / (end - start)))


def reference_planner(scenario: Scenario) -> ReferencePlanner:
    """The reference planner of a scenario's walk: its gait, as the controller assumes the COM
    height (omega), at the control rate."""
    g, c = scenario.gait, scenario.controller
    return ReferencePlanner(
        omega_for_height(c.com_height),
        g.step_duration,
        g.double_support_duration,
        g.swing_height,
        c.control_dt,
        scenario.simulation.settle_time,
        c.com_boundary,
        base_yaw_range=_base_yaw_range(scenario.hip_yaw_limit),
    )


def _base_yaw_range(limit: float | None) -> float | None:
    """How far the base's heading may be from either sole's: ``BASE_YAW_SHARE`` of the hips'
    yaw range (``RobotModel.hip_yaw_limit``), the rest left for tracking; None if the model has
    none."""
    return None if limit is None else BASE_YAW_SHARE * limit


class WalkingController:
    """Closed-loop DCM tracking (LQG) with optional online footstep adjustment."""

    def __init__(self, scenario: Scenario) -> None:
        g, c = scenario.gait, scenario.controller
        self.scenario = scenario
        self.omega = omega_for_height(c.com_height)
        self.dt = c.control_dt
        self.model = LipmModel.create(self.omega, self.dt)
        self.gains: LqrGains = design_lqr(self.model, c.lqr_q, c.lqr_r)
        self.planner = reference_planner(scenario)
        self.footsteps: FootstepPlan = scenario.footstep_plan()
        self.nominal_footsteps = self.footsteps.copy()
        # The whole walk, planned once: the nominal references (figures, and the end-of-step DCM
        # that step adjustment compares against).
        self.nominal_plan = self.planner.plan(self.footsteps.copy())
        tpp = self.planner.ticks_per_phase
        land_row = int(round(g.single_support_duration / self.dt))
        self._land_row = land_row  # ticks from a step's start to its nominal touch-down
        self._nominal_end_dcm = {
            k: self.nominal_plan.dcm[k * tpp + land_row] for k in range(1, g.steps + 1)
        }
        # step timing adaptation: ticks added to each step's single support, and the phase starts
        self._extra_ticks = np.zeros(g.steps, dtype=np.int64)
        self._set_starts(self.planner.phase_starts(self.footsteps))
        # the longest walk the timing can make (every step at step_adjustment.max_swing_time)
        self.max_ticks = self.n_ticks
        if scenario.step_adjustment.timing:
            longest = int(round(scenario.step_adjustment.max_swing_time / self.dt))
            self.max_ticks += g.steps * max(0, longest - land_row)
        # the desired ZMP is kept this far inside the soles: what the LIPM does not model
        # (swing-leg momentum, servo dynamics) moves the real ZMP around it
        margin = 2.0 * c.support_margin
        self._foot_length = scenario.robot.foot_length - margin
        self._foot_width = scenario.robot.foot_width - margin
        self._ankle_reach = 0.5 * np.array([self._foot_length, self._foot_width])
        self._horizon = c.horizon_phases
        self._adjusting = scenario.step_adjustment.enabled  # else _adjust returns False at once
        self._set_plan(self.planner.plan(self.footsteps, 0, self._horizon, lazy=True))
        start = self.footsteps.support(0)
        # The two planes' filters run the same covariance recursion: they share one inverse.
        inverse = RepeatInverse()
        self._kf = [
            make_kalman_filter(
                self.model,
                c.process_noise_std,
                c.measurement_noise_std,
                np.array([start[i], start[i]]),
                c.initial_std,
                inverse,
            )
            for i in range(2)
        ]
        # Per-tick buffers: the filter input u (1, 1) and measurement z (2, 1) columns, and the
        # LQR state [COM error, DCM error, integral] per plane (2, 3), laid out as np.array /
        # np.column_stack would make them.
        # Per filter: whether its covariance has converged bit for bit (then the steady-state
        # calls take over), and its last posterior covariance's bytes.
        self._kf_steady = [False, False]
        self._kf_posterior: list[bytes | None] = [None, None]
        self._u_column = np.zeros((1, 1))
        self._z_column = np.zeros((2, 1))
        self._lqr_state = np.zeros((2, 3))
        self._k_t = self.gains.k.T
        self._integral = np.zeros(2)
        self._last_cmp: NDArray[np.float64] | None = None
        self._com_command: NDArray[np.float64] | None = None  # (state, plane): [COM; DCM]
        self._polygon_key: tuple | None = None
        self._polygon: SupportPolygon | None = None
        self._shift = np.zeros(2)  # committed footstep shift of earlier steps
        self._offset = np.zeros(2)  # offset of the current step's landing
        self._offset_step = 0
        # per plane: has this step's DCM error been beyond the ankle's reach (residual_dcm_error)
        self._engaged = np.zeros(2, dtype=bool)
        # per plane: the ankle's reach this step, shrunk to the error where the ankle was losing
        # (the error grew with the ZMP demand past the sole toward it), and the last error seen
        self._reach = self._ankle_reach.copy()
        self._last_error = np.full(2, np.inf)
        self._clipped = _NOT_CLIPPED  # the last tick's ZMP demand beyond the support polygon
        self.adjustments: list[tuple[float, int, NDArray[np.float64]]] = []  # (time, step, offset)
        self.retimings: list[tuple[float, int, float]] = []  # (time, step, touch-down time [s])
        # early touch-down: the load on the swing foot that means it has landed [N], 0: off
        self._touchdown_load = c.touchdown_force * scenario.robot.mass * GRAVITY
        self._touchdown_ticks = int(round(c.touchdown_window / self.dt))
        self._on_time_ticks = int(round(c.touchdown_on_time / self.dt))
        self.touchdowns: list[tuple[float, int, float]] = []  # (time, step, how early [s])
        # controller.momentum_preview (set_momentum_preview): per nominal tick the references'
        # shift (plane, [COM, DCM]) and the offset planned for, and the nominal phase starts
        self._preview: NDArray[np.float64] | None = None
        self._preview_offset: NDArray[np.float64] | None = None
        self._preview_starts: list[int] = []

    def set_momentum_preview(self, offsets: NDArray[np.float64]) -> None:
        """Plan the COM and DCM references for the ZMP offset ``offsets`` [m] (nominal ticks, 2)
        that the walk's own motion will make (``walker.fullbody.preview``), times
        ``controller.momentum_preview``.

        The COM obeys the CMP ``p - o``: with the ZMP on its plan ``p``, an offset ``o`` moves the
        DCM by ``d`` with ``d' = omega (d + o)``, whose bounded solution is
        ``d(t) = -omega int_t^inf exp(-omega (s - t)) o(s) ds``, and the COM by ``e`` with
        ``e' = omega (d - e)`` from ``e = 0`` at the start (each exact for ``o`` constant over a
        tick). The LQG tracks the references plus ``(e, d)``, so the ZMP it asks for stays on its
        plan where the offset comes as planned; the momentum feed-forward adds only the part of
        the commanded motion's offset that was not planned for. Each tick reads the shift of its
        nominal tick: the same time into the same phase, so that a phase that starts early (a
        touch-down) or lasts longer (step timing) keeps its own part of it.
        """
        c = self.scenario.controller
        o = c.momentum_preview * np.asarray(offsets, dtype=float)
        n = o.shape[0]
        a = math.exp(-self.omega * self.dt)
        shift = np.zeros((n, 2, 2))
        for k in range(n - 2, -1, -1):  # the DCM's, backward from the end
            shift[k, :, 1] = a * shift[k + 1, :, 1] - (1.0 - a) * o[k]
        for k in range(n - 1):  # the COM's, forward from the start
            shift[k + 1, :, 0] = a * shift[k, :, 0] + (1.0 - a) * shift[k, :, 1]
        self._preview, self._preview_offset = shift, o
        self._preview_starts = list(self._starts_list)

    def _nominal_tick(self, tick: int, phase: int) -> int:
        """The nominal plan's tick as far into ``phase`` as ``tick`` is (the phase's last one at
        most)."""
        nominal = self._preview_starts
        k = nominal[phase] + (tick - self._starts_list[phase])
        if phase + 1 < len(nominal):
            k = min(k, nominal[phase + 1] - 1)
        return min(k, len(self._preview) - 1)

    @property
    def n_ticks(self) -> int:
        """Ticks of the whole run: the walk under its present timing and the standing tail."""
        return self._n_ticks

    def _set_starts(self, starts: NDArray[np.int64]) -> None:
        """The phases' first ticks, also as a list of ints (``bisect`` on it finds a tick's phase
        at a fraction of ``np.searchsorted``'s cost) and the run's tick count they imply."""
        self._starts = starts
        self._starts_list = [int(s) for s in starts]
        self._n_ticks = self._starts_list[-1] + self.planner.settle_ticks

    # -- support polygon ---------------------------------------------------------------------
    def support_polygon(self, row: int) -> SupportPolygon:
        """The soles on the ground at ``row``, made again only when where they are changes (a
        re-plan after a footstep adjustment moves the swing foot, not the support: step timing
        re-plans every 2-3 ticks)."""
        plan = self._plan
        side = int(plan.swing_side[row])
        left, right = plan.left_foot[row], plan.right_foot[row]
        key = (  # the exact bits (0.0 and -0.0 differ)
            side,
            (left[:2].tobytes() + plan.left_yaw[row].tobytes()) if side != LEFT else None,
            (right[:2].tobytes() + plan.right_yaw[row].tobytes()) if side != -LEFT else None,
        )
        if key != self._polygon_key or self._polygon is None:
            feet = []
            size = (self._foot_length, self._foot_width)
            if side != LEFT:
                feet.append(foot_corners(left[:2], *size, plan.left_yaw[row]))
            if side != -LEFT:
                feet.append(foot_corners(right[:2], *size, plan.right_yaw[row]))
            self._polygon = SupportPolygon.from_points(np.vstack(feet))
            self._polygon_key = key
        return self._polygon

    # -- re-planning --------------------------------------------------------------------------
    @property
    def plan(self) -> Plan:
        """The plan the controller follows now, every row sampled (its own re-plans are lazy: it
        samples the rows it reads, and a reader from outside gets the whole plan)."""
        return self._plan.complete()

    def _set_plan(self, plan: Plan) -> None:
        """Take a new (lazy) plan: each of its rows must be ``ensure``d before it is read."""
        self._plan = plan

    def _row(self, tick: int) -> int:
        """The plan's row of ``tick``, sampled."""
        row = self._plan.row(tick)
        self._plan.ensure(row)
        return row

    def _replan(self, tick: int, phase: int, swing: SwingState | None) -> None:
        """Plan phases phase..phase+horizon, continuous with the current plan at the phase start."""
        com_start = self._plan.com[self._row(int(self._starts[phase]))].copy()
        self._set_plan(
            self.planner.plan(
                self.footsteps,
                phase,
                phase + self._horizon,
                com_start,
                swing,
                self._extra_ticks,
                lazy=True,
            )
        )

    def _begin_step(self, phase: int) -> None:
        """On a new step, commit the previous step's landing offset to every later landing."""
        if phase != self._offset_step:
            self._shift += self._offset
            self._offset = np.zeros(2)
            self._offset_step = phase
            self._engaged = np.zeros(2, dtype=bool)
            self._reach = self._ankle_reach.copy()
            self._last_error = np.full(2, np.inf)

    def _detect_touchdown(self, tick: int, phase: int, foot_force: NDArray[np.float64]) -> bool:
        """End the single support now if the swing foot carries ``touchdown_force`` in the last
        ``touchdown_window`` of its swing but before its last ``touchdown_on_time``: it has
        landed early (the swing target is within millimetres of the floor for its last tens of
        milliseconds, and a pushed body brings it down), and a load the plan does not give it
        is a ZMP on a foot the LQG does not count on. The step's single support is cut to the
        ticks it has had (the re-timing of step timing adaptation: every later phase starts
        that much earlier), the double support keeps its duration. Returns whether it did.

        On time: fast steps land 10-25 ms early on every step, unpushed, with half the weight
        and more (SD 0.6 s, SL 0.27 m, 0.23 s of double support), where the swing target is
        0.5-1.5 mm above the floor; cut, every step of such a walk would start earlier than
        planned and the sagittal DCM would fall behind its reference."""
        if not (1 <= phase <= self.scenario.gait.steps):
            return False
        early = self._land_tick(phase) - tick
        if not self._on_time_ticks < early <= self._touchdown_ticks:
            # not in the swing's last window (or in the double support), or on time: in its last
            # touchdown_on_time the swing target is within about a millimetre of the floor
            return False
        side = int(self.footsteps.swing_side[phase - 1])
        if float(foot_force[0 if side == LEFT else 1]) < self._touchdown_load:
            return False
        self._extra_ticks[phase - 1] -= early
        self._set_starts(self.planner.phase_starts(self.footsteps, self._extra_ticks))
        self.touchdowns.append((tick * self.dt, phase, early * self.dt))
        self._replan(tick, phase, None)
        return True

    def _land_tick(self, phase: int) -> int:
        """The touch-down tick of step ``phase`` under the present timing (re-timed or cut)."""
        return self._starts_list[phase] + self._land_row + int(self._extra_ticks[phase - 1])

    def _adjust(self, tick: int, phase: int, row: int, dcm_est: NDArray[np.float64]) -> bool:
        sa = self.scenario.step_adjustment
        g = self.scenario.gait
        if not sa.enabled or not (1 <= phase <= g.steps):
            return False
        if sa.timing:
            return self._adjust_timing(tick, phase, row, dcm_est)
        t = tick * self.dt
        # the touch-down time: earlier touch-downs, detected, moved this step's start (shifted),
        # and its own may have been cut (late < 0); unmoved, the nominal time to the bit
        shifted = self._starts_list[phase] - phase * self.planner.ticks_per_phase
        late = self._land_tick(phase) - (phase * self.planner.ticks_per_phase + self._land_row)
        t_land = phase * g.step_duration + g.single_support_duration
        if late:
            t_land += late * self.dt
        time_left = t_land - t
        if time_left <= sa.lock_time:
            return False
        self._begin_step(phase)
        support = self.footsteps.support(phase)
        side = int(self.footsteps.swing_side[phase - 1])
        # The reach box, the ankle's reach and the clearance rule are the stance foot's: on a
        # turned foot they apply in its frame (rotation is None when it points along +x).
        stance_yaw = self.footsteps.yaw_at_phase_start(phase, -side)
        rotation = None if stance_yaw == 0.0 else rotation_2d(stance_yaw)
        if sa.prediction == "support":
            predicted = predict_end_of_step_dcm(dcm_est, support, time_left, self.omega)  # eq. (11)
            error = predicted - (self._nominal_end_dcm[phase] + self._shift)
            if rotation is not None:
                error = rotation.T @ error
        else:  # what the ankle cannot absorb of the present DCM error
            # against the nominal plan (shifted by earlier steps' offsets), not the re-planned one,
            # which this very adjustment moves
            nominal = self.nominal_plan.dcm[tick - shifted] + self._shift
            dcm_error = dcm_est - nominal if rotation is None else rotation.T @ (dcm_est - nominal)
            # The ankle is losing where the error beyond the compliance margin still grows
            # while the ZMP demand is past the sole toward it: there the LIPM's reach (the sole's
            # edge) is more than the full body has, and what it holds is at most the error it
            # has. Counted as absorbed, an error just inside the reach can go on growing with the
            # ZMP at the heel while the step lands on its plan, and the robot falls to a push
            # smaller than ones it survives (docs/step-adjustment.md).
            clipped = self._clipped if rotation is None else rotation.T @ self._clipped
            size = np.abs(dcm_error)
            losing = (
                (size > self._last_error)
                & (size > sa.margin)
                & (np.abs(clipped) > 1e-9)  # [m]
                & (np.sign(clipped) == np.sign(dcm_error))
            )
            self._last_error = size
            self._reach = np.where(losing, np.minimum(self._reach, size), self._reach)
            error = residual_dcm_error(dcm_error, self._reach, time_left, self.omega, self._engaged)
            self._engaged |= size > self._reach
        offset = landing_offset(error, sa.margin, sa.slope, np.asarray(sa.max_offset))
        # The landing moves at most max_landing_speed per plane: a change the swing foot can
        # follow. Unlimited, an error crossing the margin late in the swing moves the landing
        # centimetres within a few ticks while the foot is just above the floor: dragged back
        # that fast, the foot lands early and short, and the cut stance leaves the sideways DCM
        # outside the new sole (docs/step-adjustment.md).
        prev = self._offset if rotation is None else rotation.T @ self._offset
        most = sa.max_landing_speed * self.dt
        offset = np.clip(offset, prev - most, prev + most)
        # Never cross the stance foot: keep the foot centres at least min_foot_separation apart.
        if rotation is None:
            nominal_y = self.footsteps.landings[phase - 1, 1] - self._offset[1]
            lowest = support[1] + side * sa.min_foot_separation
        else:  # in the stance foot's frame, from its centre
            landing = self.footsteps.landings[phase - 1] - self._offset - support
            nominal_y = float((rotation.T @ landing)[1])
            lowest = side * sa.min_foot_separation
        if side * (nominal_y + offset[1]) < side * lowest:
            offset[1] = lowest - nominal_y
        if rotation is not None:
            offset = rotation @ offset
        if np.max(np.abs(offset - self._offset)) < REPLAN_TOLERANCE_M:
            return False
        self.footsteps.shift_from(phase, offset - self._offset)
        self._offset = offset
        self.adjustments.append((t, phase, offset.copy()))
        foot = self._plan.left_foot if side == LEFT else self._plan.right_foot
        foot_vel = self._plan.left_foot_velocity if side == LEFT else self._plan.right_foot_velocity
        swing = SwingState(t, foot[row].copy(), foot_vel[row].copy())
        self._replan(tick, phase, swing)
        return True

    def _adjust_timing(self, tick: int, phase: int, row: int, dcm_est: NDArray[np.float64]) -> bool:
        """Step timing adaptation: the landing and the touch-down time from one QP per tick."""
        sa = self.scenario.step_adjustment
        g = self.scenario.gait
        dt = self.dt
        start = int(self._starts[phase])
        land_tick = self._land_tick(phase)
        time_left = (land_tick - tick) * dt
        if time_left <= sa.lock_time:
            return False
        self._begin_step(phase)
        support = self.footsteps.support(phase)
        nominal_landing = self.nominal_footsteps.landings[phase - 1]
        landing_nominal = nominal_landing + self._shift
        offset_nominal = self._nominal_end_dcm[phase] - nominal_landing
        elapsed = (tick - start) * dt
        time_left_nominal = g.single_support_duration - elapsed
        if sa.prediction == "support":
            zmp = support  # eq. (11): the ZMP held on the stance foot
        else:  # the ZMP held where the ankle best resists the error, as far as it reaches
            reference = support + (landing_nominal + offset_nominal - support) * np.exp(
                -self.omega * time_left_nominal
            )  # the nominal DCM now: single support, ZMP on the stance foot
            zmp = support + np.clip(dcm_est - reference, -self._ankle_reach, self._ankle_reach)
        side = int(self.footsteps.swing_side[phase - 1])
        stance_yaw = self.footsteps.yaw_at_phase_start(phase, -side)
        lower, upper = self._reach_box(side, landing_nominal - support, stance_yaw)
        foot = self._plan.left_foot if side == LEFT else self._plan.right_foot
        foot_vel = self._plan.left_foot_velocity if side == LEFT else self._plan.right_foot_velocity
        t_min = max(sa.min_swing_time - elapsed, dt)
        t_max = max(sa.max_swing_time - elapsed, t_min)
        problem = StepTimingProblem(
            omega=self.omega,
            dcm=dcm_est,
            zmp=zmp,
            landing_nominal=landing_nominal,
            offset_nominal=offset_nominal,
            margin=sa.margin,
            time_left_nominal=time_left_nominal,
            landing_lower=lower,
            landing_upper=upper,
            time_left_min=t_min,
            time_left_max=t_max,
            swing_foot=foot[row, :2],
            max_speed=sa.max_swing_speed,
            travel_fraction=HORIZONTAL_FRACTION,
            current_landing=self.footsteps.landings[phase - 1],
            current_time_left=time_left,
            next_step=self._next_step(phase, side, landing_nominal),
            reach_origin=support,
            reach_yaw=stance_yaw,
        )
        weights = StepTimingWeights(sa.weight_landing, sa.weight_timing, sa.weight_offset)
        solution = solve_step_timing(problem, weights)
        if solution is None:
            return False
        ticks_min = int(round(sa.min_swing_time / dt))
        ticks_max = int(round(sa.max_swing_time / dt))
        swing_ticks = (tick - start) + max(1, int(round(solution.time_left / dt)))
        swing_ticks = min(max(swing_ticks, ticks_min, tick - start + 1), ticks_max)
        extra = swing_ticks - self._land_row
        offset = solution.landing - landing_nominal
        retimed = extra != self._extra_ticks[phase - 1]
        if not retimed and np.max(np.abs(offset - self._offset)) < REPLAN_TOLERANCE_M:
            return False
        t = tick * dt
        if np.max(np.abs(offset - self._offset)) >= REPLAN_TOLERANCE_M:
            self.adjustments.append((t, phase, offset.copy()))
        self.footsteps.shift_from(phase, offset - self._offset)
        self._offset = offset
        if retimed:
            self._extra_ticks[phase - 1] = extra
            self._set_starts(self.planner.phase_starts(self.footsteps, self._extra_ticks))
            self.retimings.append((t, phase, (start + swing_ticks) * dt))
        swing = SwingState(t, foot[row].copy(), foot_vel[row].copy(), from_state=True)
        self._replan(tick, phase, swing)
        return True

    def _next_step(
        self, phase: int, side: int, landing_nominal: NDArray[np.float64]
    ) -> NextStep | None:
        """The step after ``phase``'s for the timing QP's two-step lookahead, or None (one step
        looked at, or none follows). Its reach box is ``reach`` about the foot that lands now
        (the next swing is the other foot, -side), in that foot's frame."""
        sa, g = self.scenario.step_adjustment, self.scenario.gait
        if sa.lookahead_steps < 2 or phase >= g.steps:
            return None
        next_nominal = self.nominal_footsteps.landings[phase] + self._shift
        yaw = float(self.footsteps.landing_yaws[phase - 1])
        # u2 - u = gap + d2 with gap = u2_nom - u_nom: the box on u2 - u, moved by the gap
        gap = next_nominal - landing_nominal
        lower, upper = self._reach_box(-side, gap, yaw)
        gap_in_frame = gap if yaw == 0.0 else rotation_2d(yaw).T @ gap
        return NextStep(
            next_nominal,
            lower - gap_in_frame,
            upper - gap_in_frame,
            g.double_support_duration,
            g.single_support_duration,
            sa.min_swing_time,
            self.footsteps.support(phase),
            yaw,
        )

    def _reach_box(
        self, side: int, nominal: NDArray[np.float64], yaw: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Where the ``side`` foot may land about the stance foot, in the stance foot's frame
        (heading ``yaw``): ``reach`` = (back, forward, out) from its centre, and at least
        ``min_foot_separation`` to the swing foot's own side (it never crosses the stance leg).
        The box is grown to hold ``nominal`` (the nominal landing less the stance foot, world
        frame), so the planned step is always an answer. Returns (lower, upper) [m], (2,) each."""
        sa = self.scenario.step_adjustment
        back, forward, out = sa.reach
        sep = sa.min_foot_separation
        lower = np.array([-back, sep if side == LEFT else -out])
        upper = np.array([forward, out if side == LEFT else -sep])
        rel = nominal if yaw == 0.0 else rotation_2d(yaw).T @ nominal
        return np.minimum(lower, rel), np.maximum(upper, rel)

    def _next_com_command(
        self, est: NDArray[np.float64], cmp_desired: NDArray[np.float64], row: int
    ) -> NDArray[np.float64]:
        """The commanded [COM; DCM] (state, plane) one control period ahead.

        With feedback: the LIPM (eq. 3) under the desired CMP, from the previous command pulled a
        fraction ``command_sync`` toward the current estimate. The command keeps its own state so
        that the accelerations it asks for accumulate even though the robot follows with a lag,
        and the pull keeps it from drifting away from the real robot (which would make the servos
        fight the dynamics). Without feedback: the planned COM and DCM, replayed.
        """
        c = self.scenario.controller
        if not c.feedback:
            nxt_row = min(row + 1, self._plan.time.size - 1)
            self._plan.ensure(nxt_row)
            return np.stack([self._plan.com[nxt_row], self._plan.dcm[nxt_row]])
        # start + command_sync * (est.T - start) in floats, entry by entry as numpy would
        (c0, d0), (c1, d1) = est.tolist()  # (plane, [COM, DCM])
        if self._com_command is None:
            (sc0, sc1), (sd0, sd1) = (c0, c1), (d0, d1)
        else:
            (sc0, sc1), (sd0, sd1) = self._com_command.tolist()  # (state, plane)
        sync = c.command_sync
        start = np.array([
            [sc0 + sync * (c0 - sc0), sc1 + sync * (c1 - sc1)],
            [sd0 + sync * (d0 - sd0), sd1 + sync * (d1 - sd1)],
        ])  # fmt: skip
        # b_discrete (2, 1) times the CMP as a row, broadcast: the outer product @ would form,
        # bit for bit (one product per entry), without the matmul's overhead
        return self.model.a_discrete @ start + self.model.b_discrete * cmp_desired

    # -- the control law ------------------------------------------------------------------------
    def update(self, tick: int, measurement: Measurement) -> Command:
        """One control tick: estimate, (re-plan), LQR, clip, predict the COM."""
        c = self.scenario.controller
        starts = self._starts_list
        phase = bisect_right(starts, tick) - 1  # np.searchsorted(side="right") on a list
        if (
            measurement.foot_force is not None
            and self._touchdown_load > 0.0
            and self._detect_touchdown(tick, phase, measurement.foot_force)
        ):  # the swing foot has landed: without double support the next step begins now
            starts = self._starts_list
            phase = bisect_right(starts, tick) - 1
        if tick > 0 and tick == starts[phase] and phase < self.footsteps.phases:
            self._replan(tick, phase, None)
        if tick >= self._plan.last_tick:
            raise RuntimeError(f"tick {tick} is beyond the plan ({self._plan.last_tick} ticks)")
        # Kalman filter: predict with the CMP that drove the COM over the last period, correct.
        # The LIPM is driven by the CMP: the ZMP less what the angular momentum adds to it.
        offset = np.zeros(2) if measurement.zmp_offset is None else measurement.zmp_offset
        u_prev = self._last_cmp
        if c.kalman_input == "measured" and measurement.zmp is not None and u_prev is not None:
            u_prev = measurement.zmp - offset
        est = np.empty((2, 2))
        u_column, z_column = self._u_column, self._z_column
        steady, posteriors = self._kf_steady, self._kf_posterior
        for i, kf in enumerate(self._kf):
            z_column[0, 0] = measurement.com[i]
            z_column[1, 0] = measurement.dcm[i]
            if u_prev is None:
                kf.update(z_column, H=kf.H)
            elif steady[i]:
                # The covariance recursion has reached its fixed point: filterpy's steady-state
                # calls compute x exactly as predict/update would, with the same K.
                u_column[0, 0] = u_prev[i]
                kf.predict_steadystate(u=u_column)
                kf.update_steadystate(z_column)
            else:
                u_column[0, 0] = u_prev[i]
                kf.predict(u=u_column)
                # passing H tells filterpy that z is already a (dim_z, 1) column: no reshape_z
                kf.update(z_column, H=kf.H)
                # P, K and S do not depend on the data: a posterior P equal bit for bit to the
                # last tick's is a fixed point, and every later tick would repeat it.
                posterior = kf.P.tobytes()
                steady[i] = posterior == posteriors[i]
                posteriors[i] = posterior
            est[i] = kf.x[:, 0]
        shift = None
        if self._preview is not None:  # the references planned for the motion's own offset
            k = self._nominal_tick(tick, phase)
            shift = self._preview[k]
        adjusted = self._adjusting and self._adjust(
            tick, phase, self._row(tick), est[:, 1] if shift is None else est[:, 1] - shift[:, 1]
        )
        row = self._row(tick)
        plan = self._plan
        err = est - plan.state[row]  # (plane, [COM, DCM])
        if shift is not None:
            err = err - shift
        p_ref = plan.zmp[row]
        if c.feedback:
            z = self._lqr_state  # (plane, 3)
            z[:, :2] = err
            z[:, 2] = self._integral
            u = -(z @ self._k_t)[:, 0]
        else:
            u = np.zeros(2)
        demand = p_ref + u
        expected = measurement.zmp_offset_expected
        if expected is not None and shift is not None:  # what was not planned for
            expected = expected - self._preview_offset[k]
        if expected is not None and c.momentum_feedforward > 0.0:
            # The LQR's demand is where the COM's pivot (the CMP) should be. The robot's own
            # motion (on the full body mostly the swing leg's: 0.1-0.4 m of ZMP at lift-off and
            # touch-down on 0.5 s steps) moves the real pivot off the ZMP by the offset its
            # angular momentum makes; the ZMP asked for carries a fraction of the offset the
            # commanded motion makes, so that the pivot lands nearer the demand. Not the
            # measured offset: that one also holds a push's moment about the COM, and would
            # move the ZMP against every push (lowering the push thresholds).
            # It fades out as the DCM error grows over momentum_fade: recovering from a push,
            # the ZMP is the feedback's, and the re-planned swing's momentum is no forecast
            # (at full strength every re-plan of a pushed walk is a jerk of the swing foot's
            # target, and step_adjust_push_120 falls).
            error = math.hypot(float(err[0, 1]), float(err[1, 1]))
            fade = fade_out(error, *c.momentum_fade)
            if fade > 0.0:
                demand = demand + (c.momentum_feedforward * fade) * expected
        polygon = self.support_polygon(row)
        outside = not polygon.contains(demand)
        desired = polygon.closest_boundary_point(demand) if outside else demand
        self._clipped = demand - desired if outside else _NOT_CLIPPED
        if c.feedback and c.integrator and not outside:  # conditional integration: no wind-up
            self._integral += self.dt * err[:, 1]
        # The COM must move so that the whole body's ZMP is the desired one: it obeys the LIPM
        # with the CMP, which is the desired ZMP less the angular-momentum offset.
        cmp_desired = desired - offset
        self._last_cmp = cmp_desired
        self._com_command = self._next_com_command(est, cmp_desired, row)
        nxt = self._com_command
        left_yaw, right_yaw = float(plan.left_yaw[row]), float(plan.right_yaw[row])
        return Command(
            tick=tick,
            time=tick * self.dt,
            phase=phase,
            zmp_reference=p_ref.copy(),
            zmp_demand=demand,
            zmp_desired=desired,
            com_reference=plan.com[row].copy() if shift is None else plan.com[row] + shift[:, 0],
            dcm_reference=plan.dcm[row].copy() if shift is None else plan.dcm[row] + shift[:, 1],
            com_estimate=est[:, 0].copy(),
            dcm_estimate=est[:, 1].copy(),
            com_desired=nxt[0].copy(),
            com_velocity_desired=self.omega * (nxt[1] - nxt[0]),
            left_foot=plan.left_foot[row].copy(),
            right_foot=plan.right_foot[row].copy(),
            swing_side=int(plan.swing_side[row]),
            demand_outside_support=outside,
            adjusted=adjusted,
            left_foot_yaw=left_yaw,
            right_foot_yaw=right_yaw,
            heading=float(plan.base_yaw[row]),
            dcm_preview=_NO_SHIFT if shift is None else shift[:, 1].copy(),
        )

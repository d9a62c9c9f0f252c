"""The walking controller: reference plans, Kalman filter, LQR, support clipping, step adjustment.

The same object drives every backend: it sees only measurements (COM and DCM, noisy) and returns
a command (desired ZMP, the COM motion it implies, foot targets). It knows nothing of MuJoCo.
"""

from __future__ import annotations

from bisect import bisect_right
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from walker.control.adjuster import StepAdjuster
from walker.control.command import NO_SHIFT as _NO_SHIFT
from walker.control.command import NOT_CLIPPED as _NOT_CLIPPED
from walker.control.command import Command, Measurement
from walker.control.estimator import DcmEstimator
from walker.control.lipm import GRAVITY, LipmModel, omega_for_height
from walker.control.lqg import LqrGains, design_lqr
from walker.control.schedule import PhaseSchedule
from walker.control.support import SoleSupport, SupportPolygon
from walker.control.touchdown import TouchdownDetector
from walker.control.tracker import DcmTracker, MomentumPreview, fade_out
from walker.interfaces import frozen_from
from walker.planning import FootstepPlan, Plan, ReferencePlanner, SwingState
from walker.walking_state import LEFT_STANCE, RIGHT_STANCE

if TYPE_CHECKING:
    from walker.scenario import Scenario

__all__ = ["NO_ZMP_OFFSET", "Measurement", "Command", "WalkingController", "fade_out"]

# The ZMP offset of a body without angular momentum (read only; a LIPM's measurements hand out
# this one): its CMP is its ZMP, the same floats as the ZMP less +0.0, without the subtraction.
NO_ZMP_OFFSET = np.zeros(2)
NO_ZMP_OFFSET.setflags(write=False)

# The share of the hips' yaw range the plan's base heading may use against either sole (the
# gait checks keep the soles within the whole range of each other, so the soles' mean, which
# uses half, is always allowed): the rest is the joints' room for tracking.
BASE_YAW_SHARE = 0.9

# The walking state of a tick by its plan's swing side, a foot swinging (index 1 or -1)
_STANCE = (None, RIGHT_STANCE, LEFT_STANCE)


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
    """Closed-loop DCM tracking (LQG) with optional online footstep adjustment.

    It composes small units, each holding its own state: the phase schedule (``schedule``:
    when each phase starts, the walking state of a tick), the estimator (``estimator``: the
    Kalman pair), the DCM tracker (``tracker``: the LQR, its integrator, the momentum
    feed-forward, the COM command), step adjustment and timing (``adjuster``), touch-down
    detection (``touchdown``) and the momentum preview (``preview``, once set). The controller
    itself holds the plan it follows, the support polygon and the last tick's clipping.

    Args:
        scenario: the walk.
        compiled: run each tick's arithmetic as one compiled kernel (``walker.control.tick``,
            the same floats), as the full-body loop does; else in NumPy, as a LIPM walk does:
            loading numba costs a short reduced-model search more than the kernel saves it.
    """

    def __init__(self, scenario: Scenario, compiled: bool = False) -> None:
        g, c = scenario.gait, scenario.controller
        self.scenario = scenario
        self.omega = omega_for_height(c.com_height)
        self.dt = c.control_dt
        self.model = LipmModel.create(self.omega, self.dt)
        self.gains: LqrGains = design_lqr(self.model, c.lqr_q, c.lqr_r)
        self.planner = reference_planner(scenario)
        self.footsteps: FootstepPlan = scenario.footstep_plan()
        # the walk's step and phase counts (adjustments move footsteps, never add any)
        self._steps, self._phases = self.footsteps.steps, self.footsteps.phases
        self.nominal_footsteps = self.footsteps.copy()
        # The whole walk, planned once: the nominal references (figures, and the end-of-step DCM
        # that step adjustment compares against).
        self.nominal_plan = self.planner.plan(self.footsteps.copy())
        # ticks from a step's start to its nominal touch-down
        land_row = int(round(g.single_support_duration / self.dt))
        self.schedule = PhaseSchedule(self.planner, self.footsteps, land_row)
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
        ankle_reach = 0.5 * np.array([self._foot_length, self._foot_width])
        self._horizon = c.horizon_phases
        self._adjusting = scenario.step_adjustment.enabled  # else _adjust returns False at once
        self._measured_input = c.kalman_input == "measured"  # the filters' input: the ZMP's
        self._set_plan(self.planner.plan(self.footsteps, 0, self._horizon, lazy=True))
        self.estimator = DcmEstimator(
            self.model,
            c.process_noise_std,
            c.measurement_noise_std,
            self.footsteps.support(0),
            c.initial_std,
        )
        self.tracker = DcmTracker(self.model, self.gains.k, c)
        self._tick = None  # the compiled tick (ControlTick), or None: NumPy
        if compiled:
            from walker.control.tick import ControlTick

            self._tick = ControlTick(self.model, self.gains.k, c, self.tracker)
        self.adjuster = StepAdjuster(
            scenario,
            self.omega,
            self.dt,
            self.footsteps,
            self.nominal_footsteps,
            self.nominal_plan,
            self.schedule,
            ankle_reach,
        )
        # early touch-down: the load on the swing foot that means it has landed [N], 0: off
        self.touchdown = TouchdownDetector(
            c.touchdown_force * scenario.robot.mass * GRAVITY,
            int(round(c.touchdown_window / self.dt)),
            int(round(c.touchdown_on_time / self.dt)),
            self.dt,
        )
        self._support = SoleSupport(self._foot_length, self._foot_width)
        self._clipped = _NOT_CLIPPED  # the last tick's ZMP demand beyond the support polygon
        # controller.momentum_preview (set_momentum_preview), None until set
        self.preview: MomentumPreview | None = None

    def set_momentum_preview(self, offsets: NDArray[np.float64]) -> None:
        """Plan the COM and DCM references for the ZMP offset ``offsets`` [m] (nominal ticks, 2)
        that the walk's own motion will make (``walker.fullbody.preview``), times
        ``controller.momentum_preview`` (``MomentumPreview``). The LQG tracks the references
        plus the preview's shifts, so the ZMP it asks for stays on its plan where the offset
        comes as planned; the momentum feed-forward adds only the part of the commanded
        motion's offset that was not planned for."""
        o = self.scenario.controller.momentum_preview * np.asarray(offsets, dtype=float)
        starts = self.schedule.starts_list
        compiled = self._tick is not None  # the kernel where the tick is compiled too
        self.preview = MomentumPreview(o, self.omega, self.dt, starts, compiled)

    # -- the units' state, as the controller's own attributes ---------------------------------
    n_ticks = property(lambda self: self.schedule.n_ticks, doc="Ticks of the whole run: the "
                       "walk under its present timing and the standing tail.")  # fmt: skip
    adjustments = property(lambda self: self.adjuster.adjustments, doc="(time, step, offset)")
    retimings = property(lambda self: self.adjuster.retimings, doc="(time, step, touch-down)")
    touchdowns = property(lambda self: self.touchdown.touchdowns, doc="(time, step, early)")
    _starts = property(lambda self: self.schedule.starts)
    _starts_list = property(lambda self: self.schedule.starts_list)
    _extra_ticks = property(lambda self: self.schedule.extra_ticks)
    _shift = property(lambda self: self.adjuster.shift)
    _offset = property(lambda self: self.adjuster.offset)
    _reach = property(lambda self: self.adjuster._reach)
    _ankle_reach = property(lambda self: self.adjuster.ankle_reach)
    _preview = property(lambda self: None if self.preview is None else self.preview.shift)
    _preview_starts = property(lambda self: self.preview.starts)

    def _set_starts(self, starts: NDArray[np.int64]) -> None:
        self.schedule.set_starts(starts)

    def _land_tick(self, phase: int) -> int:
        return self.schedule.land_tick(phase)

    def _nominal_tick(self, tick: int, phase: int) -> int:
        """The nominal plan's tick as far into ``phase`` as ``tick`` is (the phase's last one at
        most)."""
        return self.preview.nominal_tick(tick, phase, self.schedule.starts_list)

    # -- support polygon ---------------------------------------------------------------------
    def support_polygon(self, row: int) -> SupportPolygon:
        """The soles on the ground at ``row`` of the plan followed (``SoleSupport``)."""
        return self._support.polygon(self._plan, row)

    # -- re-planning --------------------------------------------------------------------------
    @property
    def plan(self) -> Plan:
        """The plan the controller follows now, every row sampled (its own re-plans are lazy: it
        samples the rows it reads, and a reader from outside gets the whole plan)."""
        return self._plan.complete()

    def _set_plan(self, plan: Plan) -> None:
        """Take a new (lazy) plan: each of its rows must be ``ensure``d before it is read."""
        self._plan = plan
        self._plan_end = plan.last_tick  # fixed for a plan: its rows are its ticks

    def _row(self, tick: int) -> int:
        """The plan's row of ``tick``, sampled."""
        plan = self._plan
        row = plan.row(tick)
        plan.ensure(row)
        return row

    def _replan(self, tick: int, phase: int, swing: SwingState | None) -> None:
        """Plan phases phase..phase+horizon, continuous with the current plan at the phase start."""
        plan = self._plan
        com_start = plan.com_at(self.schedule.starts_list[phase] - plan.first_tick)
        self._set_plan(
            self.planner.plan(
                self.footsteps,
                phase,
                phase + self._horizon,
                com_start,
                swing,
                self.schedule.extra_ticks,
                lazy=True,
            )
        )

    def _phase(self, tick: int, foot_force: NDArray[np.float64] | None) -> int:
        """The phase of ``tick``, after an early touch-down has cut the step short and a new
        phase has been re-planned."""
        schedule = self.schedule
        phase = bisect_right(schedule.starts_list, tick) - 1  # schedule.phase(tick), inlined
        if (
            foot_force is not None
            and self.touchdown.load > 0.0
            and self._detect_touchdown(tick, phase, foot_force)
        ):  # the swing foot has landed: without double support the next step begins now
            phase = schedule.phase(tick)
        if tick == schedule.starts_list[phase] and tick > 0 and phase < self._phases:
            self._replan(tick, phase, None)
        return phase

    def _detect_touchdown(self, tick: int, phase: int, foot_force: NDArray[np.float64]) -> bool:
        """End step ``phase``'s single support now if its swing foot has landed early
        (``TouchdownDetector``): the step's single support is cut to the ticks it has had (the
        re-timing of step timing adaptation: every later phase starts that much earlier), the
        double support keeps its duration. Returns whether it did."""
        if not (1 <= phase <= self._steps):
            return False
        early = self.schedule.land_tick(phase) - tick
        touchdown = self.touchdown
        if not touchdown.in_window(early):
            return False  # not in the swing's last window (detect's first test)
        side = int(self.footsteps.swing_side[phase - 1])
        if not touchdown.detect(tick, phase, early, side, foot_force):
            return False
        self.schedule.extra_ticks[phase - 1] -= early
        self.schedule.retime(self.footsteps)
        self._replan(tick, phase, None)
        return True

    def _adjust(self, tick: int, phase: int, row: int, dcm_est: NDArray[np.float64]) -> bool:
        """Step adjustment (``StepAdjuster``) at ``tick``, re-planned if it moved the footsteps.
        Returns whether it did."""
        swing = self.adjuster.adjust(tick, phase, row, dcm_est, self._plan, self._clipped)
        if swing is None:
            return False
        self._replan(tick, phase, swing)
        return True

    # -- the control law ------------------------------------------------------------------------
    def update(self, tick: int, measurement: Measurement) -> Command:
        """One control tick: estimate, (re-plan), LQR, clip, predict the COM."""
        if self._tick is not None:
            return self._tick.update(self, tick, measurement)
        phase = self._phase(tick, measurement.foot_force)
        if tick >= self._plan_end:
            raise RuntimeError(f"tick {tick} is beyond the plan ({self._plan_end} ticks)")
        # Kalman filter: predict with the CMP that drove the COM over the last period, correct.
        # The LIPM is driven by the CMP: the ZMP less what the angular momentum adds to it.
        offset = measurement.zmp_offset
        cmp_is_zmp = offset is None or offset is NO_ZMP_OFFSET
        tracker = self.tracker
        u_prev = tracker.last_cmp
        if self._measured_input and measurement.zmp is not None and u_prev is not None:
            u_prev = measurement.zmp if cmp_is_zmp else measurement.zmp - offset
        est = self.estimator.update(measurement.com, measurement.dcm, u_prev)
        shift = None
        preview = self.preview
        if preview is not None:  # the references planned for the motion's own offset
            k = preview.nominal_tick(tick, phase, self.schedule.starts_list)
            shift = preview.shift[k]
        adjusted = self._adjusting and self._adjust(
            tick, phase, self._row(tick), est[:, 1] if shift is None else est[:, 1] - shift[:, 1]
        )
        plan = self._plan
        row = tick - plan.first_tick  # self._row(tick), inlined
        plan.ensure(row)
        err = est - plan.state[row]  # (plane, [COM, DCM])
        if shift is not None:
            err = err - shift
        p_ref = plan.zmp[row]
        demand = p_ref + tracker.feedback(err)
        expected = measurement.zmp_offset_expected
        if expected is not None and shift is not None:  # what was not planned for
            expected = expected - preview.offset[k]
        if expected is not None:  # else feedforward returns the demand as it is
            demand = tracker.feedforward(demand, expected, err)
        polygon = self._support.polygon(plan, row)  # support_polygon(row)
        outside = not polygon.contains(demand)
        desired = polygon.closest_boundary_point(demand) if outside else demand
        self._clipped = demand - desired if outside else _NOT_CLIPPED
        tracker.integrate(err, outside)
        # The COM must move so that the whole body's ZMP is the desired one: it obeys the LIPM
        # with the CMP, which is the desired ZMP less the angular-momentum offset.
        nxt = tracker.command(est, desired if cmp_is_zmp else desired - offset, plan, row)
        swing_side = plan.swing_side.item(row)
        (c0, c1), (d0, d1) = nxt.tolist()  # the commanded COM and DCM (a new array)
        omega = self.omega
        # a stance is its swing side's (schedule.state's first tests, without the call)
        state = _STANCE[swing_side] if swing_side else self.schedule.state(tick, phase, 0)
        # The plan's rows are sampled once and never written again, and nothing writes a
        # command's arrays: its fields are views of them (and of the tick's new arrays).
        return frozen_from(  # every field, walking_state too: Command(...) less 2 us
            Command,
            {
                "tick": tick,
                "time": tick * self.dt,
                "phase": phase,
                "zmp_reference": p_ref,
                "zmp_demand": demand,
                "zmp_desired": desired,
                "com_reference": plan.com[row] if shift is None else plan.com[row] + shift[:, 0],
                "dcm_reference": plan.dcm[row] if shift is None else plan.dcm[row] + shift[:, 1],
                "com_estimate": est[:, 0],
                "dcm_estimate": est[:, 1],
                "com_desired": nxt[0],
                # omega * (nxt[1] - nxt[0]) entry by entry, in floats
                "com_velocity_desired": np.array([omega * (d0 - c0), omega * (d1 - c1)]),
                "left_foot": plan.left_foot[row],
                "right_foot": plan.right_foot[row],
                "swing_side": swing_side,
                "demand_outside_support": outside,
                "adjusted": adjusted,
                "left_foot_yaw": plan.left_yaw.item(row),
                "right_foot_yaw": plan.right_yaw.item(row),
                "heading": plan.base_yaw.item(row),
                "dcm_preview": _NO_SHIFT if shift is None else shift[:, 1].copy(),
                "walking_state": state,
            },
        )

"""Online step adjustment: the landing (eq. 11-12, ``walker.control.step_adjustment``) or the
landing and the touch-down time (step timing adaptation, ``walker.control.step_timing``).

Its explicit state: the committed shift of earlier steps' landings, the current step's landing
offset, and, per plane, whether this step's DCM error has been beyond the ankle's reach, that
reach, and the last error seen; and the adjustments and re-timings it has made.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.control.constants import REPLAN_TOLERANCE_M
from walker.control.schedule import PhaseSchedule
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
from walker.planning import HORIZONTAL_FRACTION, LEFT, FootstepPlan, Plan, SwingState
from walker.planning.footsteps import rotation_2d

__all__ = ["StepAdjuster"]


class StepAdjuster:
    """Moves the current step's landing (and, with ``step_adjustment.timing``, its touch-down
    time) from the estimated DCM; each ``adjust`` returns the swing state to re-plan from when
    it changed the footsteps, else None.

    Args:
        scenario: the walk (``step_adjustment``, ``gait``).
        omega, dt: the LIPM's natural frequency [1/s] and the control period [s].
        footsteps: the footsteps it moves (the controller's, shifted in place).
        nominal_footsteps, nominal_plan: the walk as planned.
        schedule: the phase starts it re-times.
        ankle_reach: half the reduced sole (length, width) [m], (2,).
    """

    def __init__(
        self,
        scenario,
        omega: float,
        dt: float,
        footsteps: FootstepPlan,
        nominal_footsteps: FootstepPlan,
        nominal_plan: Plan,
        schedule: PhaseSchedule,
        ankle_reach: NDArray[np.float64],
    ) -> None:
        g = scenario.gait
        self.sa, self.g = scenario.step_adjustment, g
        self.omega, self.dt = omega, dt
        self.footsteps, self.nominal_footsteps = footsteps, nominal_footsteps
        self.nominal_plan, self.schedule = nominal_plan, schedule
        self.ticks_per_phase = schedule.planner.ticks_per_phase
        land_row = schedule.land_row
        tpp = self.ticks_per_phase
        # the end-of-step DCM of the nominal plan, that the adjustment compares against
        self.nominal_end_dcm = {
            k: nominal_plan.dcm[k * tpp + land_row] for k in range(1, g.steps + 1)
        }
        self.ankle_reach = ankle_reach
        self.shift = np.zeros(2)  # committed footstep shift of earlier steps
        self.offset = np.zeros(2)  # offset of the current step's landing
        self._offset_step = 0
        # per plane: has this step's DCM error been beyond the ankle's reach (residual_dcm_error)
        self._engaged = np.zeros(2, dtype=bool)
        # per plane: the ankle's reach this step, shrunk to the error where the ankle was losing
        # (the error grew with the ZMP demand past the sole toward it), and the last error seen
        self._reach = ankle_reach.copy()
        self._last_error = np.full(2, np.inf)
        self.adjustments: list[tuple[float, int, NDArray[np.float64]]] = []  # (time, step, offset)
        self.retimings: list[tuple[float, int, float]] = []  # (time, step, touch-down time [s])

    def begin_step(self, phase: int) -> None:
        """On a new step, commit the previous step's landing offset to every later landing."""
        if phase != self._offset_step:
            self.shift += self.offset
            self.offset = np.zeros(2)
            self._offset_step = phase
            self._engaged = np.zeros(2, dtype=bool)
            self._reach = self.ankle_reach.copy()
            self._last_error = np.full(2, np.inf)

    def adjust(
        self,
        tick: int,
        phase: int,
        row: int,
        dcm_est: NDArray[np.float64],
        plan: Plan,
        clipped: NDArray[np.float64],
    ) -> SwingState | None:
        """One tick's adjustment of step ``phase`` from the estimated DCM ``dcm_est`` (less the
        momentum preview's shift), on the plan followed now at ``row`` and the last tick's ZMP
        demand beyond the support polygon ``clipped``."""
        sa = self.sa
        if not sa.enabled or not (1 <= phase <= self.g.steps):
            return None
        if sa.timing:
            return self._adjust_timing(tick, phase, row, dcm_est, plan)
        time_left = self._time_left(tick, phase)
        if time_left <= sa.lock_time:
            return None
        self.begin_step(phase)
        support = self.footsteps.support(phase)
        side = int(self.footsteps.swing_side[phase - 1])
        # The reach box, the ankle's reach and the clearance rule are the stance foot's: on a
        # turned foot they apply in its frame (rotation is None when it points along +x).
        stance_yaw = self.footsteps.yaw_at_phase_start(phase, -side)
        rotation = None if stance_yaw == 0.0 else rotation_2d(stance_yaw)
        if sa.prediction == "support":
            predicted = predict_end_of_step_dcm(dcm_est, support, time_left, self.omega)  # eq. (11)
            error = predicted - (self.nominal_end_dcm[phase] + self.shift)
            if rotation is not None:
                error = rotation.T @ error
        else:
            error = self._ankle_residual(tick, phase, dcm_est, rotation, clipped, time_left)
        offset = landing_offset(error, sa.margin, sa.slope, np.asarray(sa.max_offset))
        offset = self._limit(offset, phase, side, support, rotation)
        if np.max(np.abs(offset - self.offset)) < REPLAN_TOLERANCE_M:
            return None
        self.footsteps.shift_from(phase, offset - self.offset)
        self.offset = offset
        t = tick * self.dt
        self.adjustments.append((t, phase, offset.copy()))
        foot = plan.left_foot if side == LEFT else plan.right_foot
        foot_vel = plan.left_foot_velocity if side == LEFT else plan.right_foot_velocity
        return SwingState(t, foot[row].copy(), foot_vel[row].copy())

    def _time_left(self, tick: int, phase: int) -> float:
        """The time to step ``phase``'s touch-down [s]: earlier touch-downs, detected, moved this
        step's start (shifted), and its own may have been cut (late < 0); unmoved, the nominal
        time to the bit."""
        g, tpp, land_row = self.g, self.ticks_per_phase, self.schedule.land_row
        late = self.schedule.land_tick(phase) - (phase * tpp + land_row)
        t_land = phase * g.step_duration + g.single_support_duration
        if late:
            t_land += late * self.dt
        return t_land - tick * self.dt

    def _ankle_residual(self, tick, phase, dcm_est, rotation, clipped, time_left):
        """What the ankle cannot absorb of the present DCM error (in the stance foot's frame).

        Against the nominal plan (shifted by earlier steps' offsets), not the re-planned one,
        which this very adjustment moves. The ankle is losing where the error beyond the
        compliance margin still grows while the ZMP demand is past the sole toward it: there the
        LIPM's reach (the sole's edge) is more than the full body has, and what it holds is at
        most the error it has. Counted as absorbed, an error just inside the reach can go on
        growing with the ZMP at the heel while the step lands on its plan, and the robot falls
        to a push smaller than ones it survives (docs/step-adjustment.md)."""
        sa = self.sa
        shifted = self.schedule.starts_list[phase] - phase * self.ticks_per_phase
        nominal = self.nominal_plan.dcm[tick - shifted] + self.shift
        dcm_error = dcm_est - nominal if rotation is None else rotation.T @ (dcm_est - nominal)
        clipped = clipped if rotation is None else rotation.T @ clipped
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
        return error

    def _limit(self, offset, phase, side, support, rotation):
        """The landing offset as the swing foot can follow it, off the stance foot, in world.

        The landing moves at most max_landing_speed per plane: a change the swing foot can
        follow. Unlimited, an error crossing the margin late in the swing moves the landing
        centimetres within a few ticks while the foot is just above the floor: dragged back
        that fast, the foot lands early and short, and the cut stance leaves the sideways DCM
        outside the new sole (docs/step-adjustment.md)."""
        sa = self.sa
        prev = self.offset if rotation is None else rotation.T @ self.offset
        most = sa.max_landing_speed * self.dt
        offset = np.clip(offset, prev - most, prev + most)
        # Never cross the stance foot: keep the foot centres at least min_foot_separation apart.
        if rotation is None:
            nominal_y = self.footsteps.landings[phase - 1, 1] - self.offset[1]
            lowest = support[1] + side * sa.min_foot_separation
        else:  # in the stance foot's frame, from its centre
            landing = self.footsteps.landings[phase - 1] - self.offset - support
            nominal_y = float((rotation.T @ landing)[1])
            lowest = side * sa.min_foot_separation
        if side * (nominal_y + offset[1]) < side * lowest:
            offset[1] = lowest - nominal_y
        if rotation is not None:
            offset = rotation @ offset
        return offset

    def _adjust_timing(self, tick, phase, row, dcm_est, plan) -> SwingState | None:
        """Step timing adaptation: the landing and the touch-down time from one QP per tick."""
        sa, dt = self.sa, self.dt
        start = int(self.schedule.starts[phase])
        time_left = (self.schedule.land_tick(phase) - tick) * dt
        if time_left <= sa.lock_time:
            return None
        self.begin_step(phase)
        side = int(self.footsteps.swing_side[phase - 1])
        foot = plan.left_foot if side == LEFT else plan.right_foot
        foot_vel = plan.left_foot_velocity if side == LEFT else plan.right_foot_velocity
        problem = self._timing_problem(tick, phase, dcm_est, foot[row, :2], time_left)
        weights = StepTimingWeights(sa.weight_landing, sa.weight_timing, sa.weight_offset)
        solution = solve_step_timing(problem, weights)
        if solution is None:
            return None
        ticks_min = int(round(sa.min_swing_time / dt))
        ticks_max = int(round(sa.max_swing_time / dt))
        swing_ticks = (tick - start) + max(1, int(round(solution.time_left / dt)))
        swing_ticks = min(max(swing_ticks, ticks_min, tick - start + 1), ticks_max)
        extra = swing_ticks - self.schedule.land_row
        offset = solution.landing - problem.landing_nominal
        retimed = extra != self.schedule.extra_ticks[phase - 1]
        if not retimed and np.max(np.abs(offset - self.offset)) < REPLAN_TOLERANCE_M:
            return None
        t = tick * dt
        if np.max(np.abs(offset - self.offset)) >= REPLAN_TOLERANCE_M:
            self.adjustments.append((t, phase, offset.copy()))
        self.footsteps.shift_from(phase, offset - self.offset)
        self.offset = offset
        if retimed:
            self.schedule.extra_ticks[phase - 1] = extra
            self.schedule.retime(self.footsteps)
            self.retimings.append((t, phase, (start + swing_ticks) * dt))
        return SwingState(t, foot[row].copy(), foot_vel[row].copy(), from_state=True)

    def _timing_problem(self, tick, phase, dcm_est, swing_foot, time_left) -> StepTimingProblem:
        """The step timing QP of step ``phase`` at ``tick``."""
        sa, g, dt = self.sa, self.g, self.dt
        support = self.footsteps.support(phase)
        nominal_landing = self.nominal_footsteps.landings[phase - 1]
        landing_nominal = nominal_landing + self.shift
        offset_nominal = self.nominal_end_dcm[phase] - nominal_landing
        elapsed = (tick - int(self.schedule.starts[phase])) * dt
        time_left_nominal = g.single_support_duration - elapsed
        if sa.prediction == "support":
            zmp = support  # eq. (11): the ZMP held on the stance foot
        else:  # the ZMP held where the ankle best resists the error, as far as it reaches
            reference = support + (landing_nominal + offset_nominal - support) * np.exp(
                -self.omega * time_left_nominal
            )  # the nominal DCM now: single support, ZMP on the stance foot
            zmp = support + np.clip(dcm_est - reference, -self.ankle_reach, self.ankle_reach)
        side = int(self.footsteps.swing_side[phase - 1])
        stance_yaw = self.footsteps.yaw_at_phase_start(phase, -side)
        lower, upper = self._reach_box(side, landing_nominal - support, stance_yaw)
        t_min = max(sa.min_swing_time - elapsed, dt)
        t_max = max(sa.max_swing_time - elapsed, t_min)
        return StepTimingProblem(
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
            swing_foot=swing_foot,
            max_speed=sa.max_swing_speed,
            travel_fraction=HORIZONTAL_FRACTION,
            current_landing=self.footsteps.landings[phase - 1],
            current_time_left=time_left,
            next_step=self._next_step(phase, side, landing_nominal),
            reach_origin=support,
            reach_yaw=stance_yaw,
        )

    def _next_step(
        self, phase: int, side: int, landing_nominal: NDArray[np.float64]
    ) -> NextStep | None:
        """The step after ``phase``'s for the timing QP's two-step lookahead, or None (one step
        looked at, or none follows). Its reach box is ``reach`` about the foot that lands now
        (the next swing is the other foot, -side), in that foot's frame."""
        sa, g = self.sa, self.g
        if sa.lookahead_steps < 2 or phase >= g.steps:
            return None
        next_nominal = self.nominal_footsteps.landings[phase] + self.shift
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
        sa = self.sa
        back, forward, out = sa.reach
        sep = sa.min_foot_separation
        lower = np.array([-back, sep if side == LEFT else -out])
        upper = np.array([forward, out if side == LEFT else -sep])
        rel = nominal if yaw == 0.0 else rotation_2d(yaw).T @ nominal
        return np.minimum(lower, rel), np.maximum(upper, rel)

"""The walking controller's tick with its arithmetic in one kernel call (``walker.control.
tick_kernels``): the constants it reads, the support polygon's soles it was last given, and the
questions it asks back answered as the Python units would answer them. ``WalkingController(...,
compiled=True)`` (the full-body loop) runs its ticks here; the NumPy ``update`` is the same
arithmetic, bit for bit.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numpy.typing import NDArray

from walker.control import tick_kernels as tk
from walker.control.command import NO_SHIFT, NOT_CLIPPED, Command, Measurement
from walker.control.lipm import LipmModel
from walker.control.support import SupportPolygon
from walker.control.tracker import DcmTracker, fade_out
from walker.interfaces import frozen_from
from walker.walking_state import LEFT_STANCE, RIGHT_STANCE

__all__ = ["ControlTick"]

_NOT_ESTIMATING = ~(tk.ESTIMATE | tk.GIVEN)
# The walking state of a tick by its plan's swing side, a foot swinging (index 1 or -1)
_STANCE = (None, RIGHT_STANCE, LEFT_STANCE)
# a phase without an end (the standing tail) ends past every tick
_NO_END = sys.maxsize


def _phase_ticks(ctrl, phase: int) -> tuple:
    """What the ticks of ``phase`` share under the controller's present phase starts and
    momentum preview, for ``ControlTick.update``: (the starts list, the preview, the phase's
    first tick, its end, the touch-down window [lo, hi) in which ``ctrl._phase`` may detect a
    landing, the phase, and the preview's nominal tick as ``min(tick + shift, cap)``: a tick
    strictly inside the phase and outside the window is in ``phase`` with no re-plan and no
    touch-down test to make, and its nominal tick is ``preview.nominal_tick``'s.
    """
    schedule, preview, touchdown = ctrl.schedule, ctrl.preview, ctrl.touchdown
    starts = schedule.starts_list
    first = starts[phase]
    end = starts[phase + 1] if phase + 1 < len(starts) else _NO_END
    lo = hi = 0
    if touchdown.load > 0.0 and 1 <= phase <= ctrl._steps:
        lo, hi = touchdown.window(schedule.land_tick(phase))  # where _detect_touchdown looks
    shift, cap = (0, -1) if preview is None else preview.nominal_span(phase, first)
    return starts, preview, first, end, lo, hi, phase, shift, cap


class ControlTick:
    """Runs ``control_tick`` for a controller: its constants, the dummies of what a tick does
    not have, and the soles (``key``) of the support polygon it was last given.

    Args:
        model: the discrete LIPM.
        k: the LQR gain (1, 3).
        controller: the scenario's ``controller`` section.
        tracker: the DCM tracker whose state (integral, CMP, command) the kernel updates.
    """

    def __init__(
        self,
        model: LipmModel,
        k: NDArray[np.float64],
        controller,
        tracker: DcmTracker,
    ) -> None:
        c = controller
        cfg = np.zeros(tk.CFG_SIZE)
        cfg[tk.C_FEEDBACK] = 1.0 if c.feedback else 0.0
        cfg[tk.C_INTEGRATOR] = 1.0 if c.integrator else 0.0
        cfg[tk.C_DT], cfg[tk.C_SYNC], cfg[tk.C_OMEGA] = c.control_dt, c.command_sync, model.omega
        cfg[tk.C_FEEDFORWARD] = c.momentum_feedforward
        cfg[tk.C_FADE_START], cfg[tk.C_FADE_END] = c.momentum_fade
        cfg[tk.C_K : tk.C_K + 3] = k[0]
        cfg[tk.C_AD : tk.C_AD + 4] = model.a_discrete.ravel()
        cfg[tk.C_BD : tk.C_BD + 2] = model.b_discrete[:, 0]
        self.cfg = cfg
        self.fade = tuple(c.momentum_fade)
        self.tracker = tracker
        self._feedback = c.feedback
        self._measured_input = c.kalman_input == "measured"
        # the soles the polygon was made of: side, left x y z yaw, right x y z yaw (NaN: none)
        self.key = np.full(9, np.nan)
        self.polygon: SupportPolygon | None = None
        # what a tick may not have (never written; writable, as the arrays they stand for)
        self._zeros = np.zeros(2)
        self._zeros_2x2 = np.zeros((2, 2))
        self._no_steady = np.zeros((4, 2, 2))
        self._no_shift = np.zeros((1, 2, 2))
        self._no_offsets = np.zeros((1, 2))
        self._no_edges = np.zeros((0, 3))
        # the command's fields in the block, in Command's order (slices made once, not per tick)
        self._slices = tuple(
            slice(i, i + n)
            for i, n in (
                (tk.ZMP_REFERENCE, 2), (tk.DEMAND, 2), (tk.DESIRED, 2), (tk.COM_REFERENCE, 2),
                (tk.DCM_REFERENCE, 2), (tk.COM_ESTIMATE, 2), (tk.DCM_ESTIMATE, 2),
                (tk.COM_DESIRED, 2), (tk.COM_VELOCITY, 2), (tk.LEFT_FOOT, 3), (tk.RIGHT_FOOT, 3),
                (tk.DCM_PREVIEW, 2),
            )
        )  # fmt: skip
        self._dt = c.control_dt
        # what the last phase's ticks share (``_phase_ticks``); none yet
        self._phase_ticks: tuple = (None,) * 9

    def update(self, ctrl, tick: int, measurement: Measurement) -> Command:
        """``ctrl.update`` (a ``WalkingController``'s tick), its arithmetic in the kernel: the
        same command, bit for bit, as the NumPy units make it."""
        m, schedule, preview = measurement, ctrl.schedule, ctrl.preview
        c = self._phase_ticks
        if (
            c[0] is schedule.starts_list
            and c[1] is preview
            and c[2] < tick < c[3]
            and not c[4] <= tick < c[5]
        ):  # inside the phase, out of its touch-down window: ctrl._phase's answer, without it
            phase = c[6]
        else:
            phase = ctrl._phase(tick, m.foot_force)
            c = self._phase_ticks = _phase_ticks(ctrl, phase)
        k = min(tick + c[7], c[8])  # preview.nominal_tick(tick, phase, ...), -1 without one
        if tick >= ctrl._plan_end:
            raise RuntimeError(f"tick {tick} is beyond the plan ({ctrl._plan_end} ticks)")
        tracker = self.tracker
        # Kalman filter: predict with the CMP that drove the COM over the last period, correct.
        # The LIPM is driven by the CMP: the ZMP less what the angular momentum adds to it.
        offset = self._zeros if m.zmp_offset is None else m.zmp_offset
        u_prev = tracker.last_cmp
        measured = self._measured_input and m.zmp is not None and u_prev is not None
        estimator = ctrl.estimator
        pair = None if u_prev is None else estimator._steady or estimator.steady_pair()
        if pair is None:  # the filters' transient (filterpy), or the first tick
            u = m.zmp - offset if measured else u_prev
            est, flags = estimator.update(m.com, m.dcm, u), tk.GIVEN
        else:  # both planes' steady step, in the kernel
            est, flags = None, tk.ESTIMATE | (tk.MEASURED_INPUT if measured else 0)
        out = np.empty(tk.OUT_SIZE)  # the tick's numbers; the command's arrays are views of it
        adjusted = False
        if ctrl._adjusting:  # the estimate first, for the step adjustment
            adjusted = self._adjust(ctrl, tick, phase, flags, k, est, pair, m, offset, out)
            flags = 0
        plan = ctrl._plan
        row = tick - plan.first_tick  # ctrl._row(tick), inlined
        plan.ensure(row)
        if not self._feedback:  # the command replays the plan's next row: sample it
            plan.ensure(min(row + 1, plan.time.size - 1))
        # The COM must move so that the whole body's ZMP is the desired one: it obeys the LIPM
        # with the CMP, which is the desired ZMP less the angular-momentum offset.
        outside = self._call(
            flags | tk.TRACK, row, k, est, pair, m, offset, plan, preview, ctrl, out
        )
        ctrl._clipped = out[tk.CLIPPED : tk.CLIPPED + 2] if outside else NOT_CLIPPED
        swing_side = plan.swing_side.item(row)
        # a stance is its swing side's (schedule.state's first tests, without the call)
        state = _STANCE[swing_side] if swing_side else schedule.state(tick, phase, 0)
        s = self._slices
        return frozen_from(  # every field, walking_state too: Command(...) less 2 us
            Command,
            {
                "tick": tick,
                "time": tick * self._dt,
                "phase": phase,
                "zmp_reference": out[s[0]],
                "zmp_demand": out[s[1]],
                "zmp_desired": out[s[2]],
                "com_reference": out[s[3]],
                "dcm_reference": out[s[4]],
                "com_estimate": out[s[5]],
                "dcm_estimate": out[s[6]],
                "com_desired": out[s[7]],
                "com_velocity_desired": out[s[8]],
                "left_foot": out[s[9]],
                "right_foot": out[s[10]],
                "swing_side": swing_side,
                "demand_outside_support": outside,
                "adjusted": adjusted,
                "left_foot_yaw": plan.left_yaw.item(row),
                "right_foot_yaw": plan.right_yaw.item(row),
                "heading": plan.base_yaw.item(row),
                "dcm_preview": NO_SHIFT if k < 0 else out[s[11]],
                "walking_state": state,
            },
        )

    def _adjust(self, ctrl, tick: int, phase: int, flags: int, k: int, est, pair, measurement,
                offset, out: NDArray[np.float64]) -> bool:  # fmt: skip
        """The tick's estimate into ``out`` (``_call`` without TRACK), then the controller's step
        adjustment (``ctrl._adjust``) from it; returns whether the footsteps moved."""
        preview = ctrl.preview
        self._call(flags, 0, k, est, pair, measurement, offset, ctrl._plan, preview, None, out)
        dcm_est = out[tk.DCM_ESTIMATE : tk.DCM_ESTIMATE + 2]
        if k >= 0:  # the references planned for the motion's own offset
            dcm_est = dcm_est - preview.shift[k][:, 1]
        return ctrl._adjust(tick, phase, ctrl._row(tick), dcm_est)

    def _call(self, flags: int, row: int, k: int, est, pair, measurement, offset, plan, preview,
            ctrl, out: NDArray[np.float64]) -> int:  # fmt: skip
        """One call of ``control_tick`` (and as many again as its questions need).

        Args:
            flags: ESTIMATE (with MEASURED_INPUT) or GIVEN, and/or TRACK.
            row, k: the plan's row; the momentum preview's nominal tick (-1: no preview).
            est: the estimate (plane, [COM, DCM]) [m] with GIVEN, else None.
            pair: the estimator's steady pair with ESTIMATE, else None.
            measurement: the tick's ``Measurement``; ``offset`` its ZMP offset (zeros if None).
            plan, preview: the plan followed, the ``MomentumPreview`` (or None).
            ctrl: the controller (its ``support_polygon`` is asked when the soles change), or
                None without TRACK.
            out: the tick's block, written.

        Returns:
            Whether the demand is outside the support polygon (with TRACK).
        """
        z, t = self._zeros, self.tracker
        zmp = z if measurement.zmp is None else measurement.zmp
        expected = measurement.zmp_offset_expected
        if expected is None:
            expected = z
        else:
            flags |= tk.EXPECTED
        if pair is None:
            steady, x = self._no_steady, self._zeros_2x2
        else:
            steady, x = pair.constants, pair.state
        if est is None:
            est = self._zeros_2x2
        if k < 0:
            shift, planned, k = self._no_shift, self._no_offsets, 0
        else:
            shift, planned = preview.shift, preview.offset
            flags |= tk.PREVIEW
        if t.com_command is not None:
            flags |= tk.HAS_COMMAND
        polygon = self.polygon
        if polygon is None:
            edges = self._no_edges
        else:
            edges = polygon.edge_rows
        inside, fade = -1, math.nan
        while True:
            code = tk.control_tick(
                flags, row, k, inside, fade, self.cfg, steady, x, est, measurement.com,
                measurement.dcm, zmp, offset, expected, plan.state, plan.zmp, plan.left_foot,
                plan.right_foot, plan.left_yaw, plan.right_yaw, plan.swing_side, shift, planned,
                self.key, edges, t.integral, t.cmp_buffer, t.command_buffer, out,
            )  # fmt: skip
            if code >= 0:
                break
            flags &= _NOT_ESTIMATING  # the estimate is in the block
            if code == tk.NEED_POLYGON:
                polygon = self._take_polygon(ctrl.support_polygon(row), plan, row)
                edges = polygon.edge_rows
            elif code == tk.NEED_CONTAINS:
                inside = 1 if polygon.contains(out[tk.DEMAND : tk.DEMAND + 2]) else 0
            elif code == tk.NEED_CLOSEST:
                demand = out[tk.DEMAND : tk.DEMAND + 2]
                out[tk.DESIRED : tk.DESIRED + 2] = polygon.closest_boundary_point(demand)
                inside = tk.CLIPPED_GIVEN
            else:  # NEED_FADE
                error = math.hypot(out[tk.ERROR + 1], out[tk.ERROR + 3])
                fade = fade_out(error, *self.fade)
        if code == tk.ESTIMATED:
            return False
        t.last_cmp, t.com_command = t.cmp_buffer, t.command_buffer
        return code == 1

    def _take_polygon(self, polygon: SupportPolygon, plan, row: int) -> SupportPolygon:
        """Remember ``polygon`` as the one of the soles at ``row`` (``key``)."""
        key = self.key
        key[0] = plan.swing_side[row]
        key[1:4] = plan.left_foot[row]
        key[4] = plan.left_yaw[row]
        key[5:8] = plan.right_foot[row]
        key[8] = plan.right_yaw[row]
        self.polygon = polygon
        return polygon

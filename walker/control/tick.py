"""The walking controller's tick with its arithmetic in one kernel call (``walker.control.
tick_kernels``): the constants it reads, the support polygon's soles it was last given, what it
knows of the tick's phase and plan, and the questions it asks back answered as the Python units
would answer them. ``WalkingController(..., compiled=True)`` (the full-body loop) runs its ticks
here; the NumPy ``update`` is the same arithmetic, bit for bit.

A tick inside a phase (past its first tick, out of its touch-down window) on rows of the plan
already sampled, with the filters in their steady state, is one kernel call on arrays held from
the last tick (``_fast``): the kernel tests that the tick is such a one (``FAST``) before it
changes anything. Any other tick takes ``_update``, which asks the controller's units (the
phase and its re-plans, the filters' transient, the step adjustment, the plan's sampling).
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

__all__ = ["ControlTick"]

# a phase without an end (the standing tail) ends past every tick
_NO_END = sys.maxsize
# a done tick's code (``tick_kernels.decode``): (outside, walking state, swing side)
_DONE = tuple(tk.decode(code) for code in range(tk.ESTIMATED))
_NAN = math.nan
_RE_CALL = ~(tk.ESTIMATE | tk.FAST)  # a call again: the estimate is in the block
# the command's arrays in the block
_ZR, _DM, _DS = slice(tk.ZMP_REFERENCE, tk.ZMP_REFERENCE + 2), slice(2, 4), slice(4, 6)
_CR, _DR = slice(tk.COM_REFERENCE, tk.COM_REFERENCE + 2), slice(8, 10)
_CE, _DE = slice(tk.COM_ESTIMATE, tk.COM_ESTIMATE + 2), slice(12, 14)
_CD, _CV = slice(tk.COM_DESIRED, tk.COM_DESIRED + 2), slice(16, 18)
_LF, _RF = slice(tk.LEFT_FOOT, tk.LEFT_FOOT + 3), slice(tk.RIGHT_FOOT, tk.RIGHT_FOOT + 3)
_PV, _CL = slice(tk.DCM_PREVIEW, tk.DCM_PREVIEW + 2), slice(tk.CLIPPED, tk.CLIPPED + 2)
_YAWS = slice(tk.YAWS, tk.YAWS + 3)
assert (_DM.start, _DS.start, _DR.start, _DE.start, _CV.start) == (
    tk.DEMAND, tk.DESIRED, tk.DCM_REFERENCE, tk.DCM_ESTIMATE, tk.COM_VELOCITY,
)  # fmt: skip


def _phase_ticks(ctrl, phase: int) -> tuple:
    """What the ticks of ``phase`` share under the controller's present phase starts and
    momentum preview: (the starts list, the preview, the phase, the ``ints`` entries from
    I_FIRST to I_CAP and I_DOUBLE_FROM's): the phase's first tick, its end, the touch-down window
    [lo, hi) in which ``ctrl._phase`` may detect a landing, the preview's nominal tick as
    ``min(tick + shift, cap)`` (cap -1: no preview), and the first tick without a swing that is
    double support. A tick strictly inside the phase and outside the window is in ``phase``
    with no re-plan and no touch-down test to make.
    """
    schedule, preview, touchdown = ctrl.schedule, ctrl.preview, ctrl.touchdown
    starts = schedule.starts_list
    first = starts[phase]
    end = starts[phase + 1] if phase + 1 < len(starts) else _NO_END
    lo = hi = 0
    if touchdown.load > 0.0 and 1 <= phase <= ctrl._steps:
        lo, hi = touchdown.window(schedule.land_tick(phase))  # where _detect_touchdown looks
    shift, cap = (0, -1) if preview is None else preview.nominal_span(phase, first)
    double = schedule.double_support_from(phase)
    return starts, preview, phase, first, end, lo, hi, shift, cap, double


class ControlTick:
    """Runs ``control_tick`` for a controller: its constants, the dummies of what a tick does
    not have, what it knows of the tick's phase and plan (``ints``), and the support polygon it
    was last given (its soles in ``cfg``).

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
        cfg = np.full(tk.CFG_SIZE, np.nan)  # the soles (C_KEY on): none yet
        cfg[tk.C_FEEDBACK] = 1.0 if c.feedback else 0.0
        cfg[tk.C_INTEGRATOR] = 1.0 if c.integrator else 0.0
        cfg[tk.C_DT], cfg[tk.C_SYNC], cfg[tk.C_OMEGA] = c.control_dt, c.command_sync, model.omega
        cfg[tk.C_FEEDFORWARD] = c.momentum_feedforward
        cfg[tk.C_FADE_START], cfg[tk.C_FADE_END] = c.momentum_fade
        cfg[tk.C_K : tk.C_K + 3] = k[0]
        cfg[tk.C_AD : tk.C_AD + 4] = model.a_discrete.ravel()
        cfg[tk.C_BD : tk.C_BD + 2] = model.b_discrete[:, 0]
        self.cfg = cfg
        self.ints = np.zeros(tk.INTS_SIZE, dtype=np.int64)
        self.fade = tuple(c.momentum_fade)
        self.tracker = tracker
        self._feedback = c.feedback
        self._measured_input = c.kalman_input == "measured"
        self.polygon: SupportPolygon | None = None
        # what a tick may not have (never written; writable, as the arrays they stand for)
        self._zeros = np.zeros(2)
        self._no_steady = np.zeros((4, 2, 2))
        self._no_state = np.zeros((2, 2))
        self._no_shift = np.zeros((1, 2, 2))
        self._no_offsets = np.zeros((1, 2))
        self._no_edges = np.zeros((0, 3))
        self._dt = c.control_dt
        # what the last phase's ticks share (``_phase_ticks``); none yet
        self._phase_ticks: tuple = (None,) * 10
        # the plan whose block and swing sides ``ints`` describes, and them
        self._plan = None
        self._plan_arrays: tuple = ()
        # a steady tick's call (``update``): (plan, starts, preview, flags, arrays), or None
        self._fast: tuple | None = None

    def __getstate__(self) -> dict:
        """Its state without what it holds of the controller's (a copy asks for it again)."""
        state = self.__dict__.copy()
        state["_fast"], state["_plan"], state["_plan_arrays"] = None, None, ()
        state["_phase_ticks"] = (None,) * 10
        return state

    def update(self, ctrl, tick: int, measurement: Measurement) -> Command:
        """``ctrl.update`` (a ``WalkingController``'s tick), its arithmetic in the kernel: the
        same command, bit for bit, as the NumPy units make it."""
        m, fast, slow, asked = measurement, self._fast, True, None
        if not (
            fast is None
            or fast[0] is not ctrl._plan
            or fast[1] is not ctrl.schedule.starts_list
            or fast[2] is not ctrl.preview
            or m.zmp is None
        ):
            phase, slow = self._phase_ticks[2], False
            if fast[5] <= tick < fast[6]:  # in the touch-down window: the controller's own test
                phase = asked = ctrl._phase(tick, m.foot_force)
                slow = ctrl._plan is not fast[0] or ctrl.schedule.starts_list is not fast[1]
        if not slow:
            flags, offset, expected = fast[3], m.zmp_offset, m.zmp_offset_expected
            if offset is None:
                offset = self._zeros
            if expected is None:
                expected = self._zeros
            else:
                flags |= tk.EXPECTED
            out = np.empty(tk.OUT_SIZE)  # the tick's numbers; the command's arrays view it
            arrays, adjusted = fast[4], False
            code = tk.control_tick(flags, tick, -1, _NAN, m.com, m.dcm, m.zmp, offset, expected,
                                   out, *arrays)  # fmt: skip
            if code == tk.NEED_SLOW:  # not a tick of the phase and rows it knows: nothing done
                slow = True
            elif code < 0:
                inputs = (m.com, m.dcm, m.zmp, offset, expected, out)
                code = self._answer(code, flags, tick, inputs, arrays, ctrl)
        if slow:  # (a landing in the touch-down window: ``asked`` is its new phase)
            phase, code, out, flags, adjusted = self._update(ctrl, tick, m, asked)
        outside, state, swing_side = _DONE[code]
        ctrl._clipped = out[_CL] if outside else NOT_CLIPPED
        left_yaw, right_yaw, heading = out[_YAWS].tolist()
        return frozen_from(  # every field, walking_state too: Command(...) less 2 us
            Command,
            {
                "tick": tick,
                "time": tick * self._dt,
                "phase": phase,
                "zmp_reference": out[_ZR],
                "zmp_demand": out[_DM],
                "zmp_desired": out[_DS],
                "com_reference": out[_CR],
                "dcm_reference": out[_DR],
                "com_estimate": out[_CE],
                "dcm_estimate": out[_DE],
                "com_desired": out[_CD],
                "com_velocity_desired": out[_CV],
                "left_foot": out[_LF],
                "right_foot": out[_RF],
                "swing_side": swing_side,
                "demand_outside_support": outside,
                "adjusted": adjusted,
                "left_foot_yaw": left_yaw,
                "right_foot_yaw": right_yaw,
                "heading": heading,
                "dcm_preview": out[_PV] if flags & tk.PREVIEW else NO_SHIFT,
                "walking_state": state,
            },
        )

    def _phase(self, ctrl, tick: int, m: Measurement) -> tuple:
        """The tick's phase (``ctrl._phase``, which re-plans at a phase's start and tests for a
        touch-down in its window, asked only there) and what its ticks share
        (``_phase_ticks``), into ``ints`` when they change."""
        c = self._phase_ticks
        if (
            c[0] is ctrl.schedule.starts_list
            and c[1] is ctrl.preview
            and c[3] < tick < c[4]
            and not c[5] <= tick < c[6]
        ):  # inside the phase, out of its touch-down window: ctrl._phase's answer, without it
            return c
        return self._phase_of(ctrl, ctrl._phase(tick, m.foot_force))

    def _phase_of(self, ctrl, phase: int) -> tuple:
        """What the ticks of ``phase`` share (``_phase_ticks``), into ``ints`` if it is new."""
        c = self._phase_ticks
        if c[0] is ctrl.schedule.starts_list and c[1] is ctrl.preview and c[2] == phase:
            return c
        c = self._phase_ticks = _phase_ticks(ctrl, phase)
        ints = self.ints
        ints[tk.I_FIRST], ints[tk.I_END], ints[tk.I_SHIFT], ints[tk.I_CAP] = c[3], c[4], c[7], c[8]
        ints[tk.I_DOUBLE_FROM] = c[9]
        return c

    def _update(self, ctrl, tick: int, m: Measurement, phase: int | None = None) -> tuple:
        """``update``'s tick through the controller's units: the phase (and its re-plans; given:
        ``ctrl._phase`` has been asked), the filters' transient, the step adjustment and the
        plan's sampling. Returns (phase, the kernel's code, the block, its flags, adjusted)."""
        self._fast = None
        c = self._phase(ctrl, tick, m) if phase is None else self._phase_of(ctrl, phase)
        phase = c[2]
        k = min(tick + c[7], c[8])  # preview.nominal_tick(tick, phase, ...), -1 without one
        if tick >= ctrl._plan_end:
            raise RuntimeError(f"tick {tick} is beyond the plan ({ctrl._plan_end} ticks)")
        # Kalman filter: predict with the CMP that drove the COM over the last period, correct.
        # The LIPM is driven by the CMP: the ZMP less what the angular momentum adds to it.
        tracker, estimator = self.tracker, ctrl.estimator
        offset = self._zeros if m.zmp_offset is None else m.zmp_offset
        u_prev = tracker.last_cmp
        measured = self._measured_input and m.zmp is not None and u_prev is not None
        pair = None if u_prev is None else estimator._steady or estimator.steady_pair()
        out = np.empty(tk.OUT_SIZE)  # the tick's numbers; the command's arrays are views of it
        flags = tk.PREVIEW if k >= 0 else 0
        if pair is None:  # the filters' transient (filterpy), or the first tick: into the block
            est = estimator.update(m.com, m.dcm, m.zmp - offset if measured else u_prev)
            out[tk.COM_ESTIMATE : tk.COM_ESTIMATE + 2] = est[:, 0]
            out[tk.DCM_ESTIMATE : tk.DCM_ESTIMATE + 2] = est[:, 1]
            steady = None
        else:  # both planes' steady step, in the kernel
            flags |= tk.ESTIMATE | (tk.MEASURED_INPUT if measured else 0)
            steady = (pair.constants, pair.state)
        adjusted = False
        if ctrl._adjusting:  # the estimate first, for the step adjustment
            adjusted = self._adjust(ctrl, tick, phase, flags, k, steady, m, offset, out)
            flags &= ~tk.ESTIMATE
        plan = ctrl._plan
        row = tick - plan.first_tick  # ctrl._row(tick), inlined
        plan.ensure(row)
        if not self._feedback:  # the command replays the plan's next row: sample it
            plan.ensure(min(row + 1, plan.time.size - 1))
        arrays = self._arrays(ctrl, plan, steady, k)
        if tracker.com_command is not None:
            flags |= tk.HAS_COMMAND
        inputs = self._inputs(m, offset, out)
        flags |= tk.TRACK | (0 if inputs[4] is self._zeros else tk.EXPECTED)
        code = tk.control_tick(flags, tick, -1, _NAN, *inputs, *arrays)
        if code < 0:
            code = self._answer(code, flags, tick, inputs, arrays, ctrl)
        tracker.last_cmp, tracker.com_command = tracker.cmp_buffer, tracker.command_buffer
        if pair is not None and pair is estimator._steady and self._feedback:
            self._steady_calls(ctrl, plan, c, flags, arrays)
        return phase, code, out, flags, adjusted

    def _steady_calls(self, ctrl, plan, c: tuple, flags: int, arrays: tuple) -> None:
        """The filters have converged: the next ticks of this phase (``c``) and rows, without a
        step adjustment, are one kernel call each (``_fast``) with ``arrays`` (made again if
        the tick took another polygon)."""
        if ctrl._adjusting:
            return
        if self.polygon is None or arrays[8] is not self.polygon.edge_rows:
            arrays = (*arrays[:8], self.polygon.edge_rows, arrays[9])
        base = tk.ESTIMATE | tk.FAST | tk.TRACK | tk.HAS_COMMAND | (flags & tk.PREVIEW)
        base |= tk.MEASURED_INPUT if self._measured_input else 0
        self._fast = (plan, c[0], c[1], base, arrays, c[5], c[6])

    def _inputs(self, m: Measurement, offset, out: NDArray[np.float64]) -> tuple:
        """The kernel's per-tick arrays: the measured COM, DCM, ZMP, its offset, the expected
        offset (zeros for what the tick does not have) and the block."""
        zmp = self._zeros if m.zmp is None else m.zmp
        expected = m.zmp_offset_expected
        return m.com, m.dcm, zmp, offset, self._zeros if expected is None else expected, out

    def _arrays(self, ctrl, plan, steady: tuple | None, k: int) -> tuple:
        """The kernel's arrays from ``ints`` on, for ``plan`` (its block and rows into ``ints``
        when it is a new one, its sampled rows always), the steady filters (None: the
        transient's dummies) and the preview (``k`` < 0: none)."""
        ints = self.ints
        if plan is not self._plan:
            block = plan.block()
            if block is None:
                raise ValueError("the compiled tick follows plans of ReferencePlanner.plan only")
            self._plan, self._plan_arrays = plan, (block, plan.swing_side)
            ints[tk.I_PLAN_FIRST], ints[tk.I_ROWS] = plan.first_tick, plan.time.size
        ints[tk.I_SAMPLED_FIRST], ints[tk.I_SAMPLED_END] = plan.sampled_span()
        preview = ctrl.preview
        shift, planned = (
            (self._no_shift, self._no_offsets) if k < 0 else (preview.shift, preview.offset)
        )
        matrices, x = (self._no_steady, self._no_state) if steady is None else steady
        edges = self._no_edges if self.polygon is None else self.polygon.edge_rows
        return (ints, self.cfg, matrices, x, *self._plan_arrays, shift, planned, edges,
                self.tracker.state)  # fmt: skip

    def _answer(self, code: int, flags: int, tick: int, inputs: tuple, arrays: tuple,
                ctrl) -> int:  # fmt: skip
        """Answer the kernel's questions (``NEED_*``) and call it again until it is done; returns
        its code. ``inputs`` and ``arrays``: the arguments it was called with."""
        out = inputs[5]
        inside, fade = -1, _NAN
        polygon = self.polygon
        while code < 0:
            flags &= _RE_CALL  # the estimate is in the block
            if code == tk.NEED_POLYGON:
                row = tick - ctrl._plan.first_tick
                polygon = self._take_polygon(ctrl.support_polygon(row), ctrl._plan, row)
                arrays = (*arrays[:8], polygon.edge_rows, arrays[9])
                self._fast = None  # its arrays hold the last polygon's edges
            elif code == tk.NEED_CONTAINS:
                inside = 1 if polygon.contains(out[_DM]) else 0
            elif code == tk.NEED_CLOSEST:
                out[_DS] = polygon.closest_boundary_point(out[_DM])
                inside = tk.CLIPPED_GIVEN
            else:  # NEED_FADE
                error = math.hypot(out[tk.ERROR + 1], out[tk.ERROR + 3])
                fade = fade_out(error, *self.fade)
            code = tk.control_tick(flags, tick, inside, fade, *inputs, *arrays)
        return code

    def _adjust(self, ctrl, tick: int, phase: int, flags: int, k: int, steady, m, offset,
                out: NDArray[np.float64]) -> bool:  # fmt: skip
        """The tick's estimate into ``out`` (the kernel without TRACK), then the controller's
        step adjustment (``ctrl._adjust``) from it; returns whether the footsteps moved."""
        plan, preview = ctrl._plan, ctrl.preview
        arrays = self._arrays(ctrl, plan, steady, k)
        tk.control_tick(flags, tick, -1, _NAN, *self._inputs(m, offset, out), *arrays)
        dcm_est = out[_DE]
        if k >= 0:  # the references planned for the motion's own offset
            dcm_est = dcm_est - preview.shift[k][:, 1]
        return ctrl._adjust(tick, phase, ctrl._row(tick), dcm_est)

    def _take_polygon(self, polygon: SupportPolygon, plan, row: int) -> SupportPolygon:
        """Remember ``polygon`` as the one of the soles at ``row`` (in ``cfg`` from C_KEY)."""
        key = self.cfg[tk.C_KEY : tk.C_KEY + 9]
        key[0] = plan.swing_side[row]
        key[1:4] = plan.left_foot[row]
        key[4] = plan.left_yaw[row]
        key[5:8] = plan.right_foot[row]
        key[8] = plan.right_yaw[row]
        self.polygon = polygon
        return polygon

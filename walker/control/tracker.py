"""The DCM tracker: the LQR with its integrator, the momentum feed-forward, the COM command, and
the momentum preview's reference shifts.

Its explicit state: the LQR's integral of the DCM error, the CMP it asked for last tick (the
estimator's next input), the commanded [COM; DCM] it integrates, and the state vector it fills
in place each tick.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.control.lipm import LipmModel, add_column_times_row
from walker.copies import copy_with_views

__all__ = ["DcmTracker", "MomentumPreview", "fade_out"]


def fade_out(error: float, start: float, end: float) -> float:
    """1 up to an ``error`` of ``start``, 0 from ``end`` on, linear between (``start < end``)."""
    return min(1.0, max(0.0, (end - error) / (end - start)))


class DcmTracker:
    """LQR tracking of the DCM reference (with an integrator), the momentum feed-forward on the
    ZMP it asks for, and the COM command that ZMP implies.

    Args:
        model: the discrete LIPM.
        k: the LQR gain, (1, 3) on [COM error, DCM error, integral].
        controller: the scenario's ``controller`` section.
    """

    def __init__(self, model: LipmModel, k: NDArray[np.float64], controller) -> None:
        self.model = model
        self.c = controller
        self.dt = controller.control_dt
        # the LQR state [COM error, DCM error, integral] per plane (2, 3), as np.column_stack
        # would lay it out
        self._lqr_state = np.zeros((2, 3))
        self._k_t = k.T
        # the discrete LIPM's matrices, bound once (the model is frozen), and b_discrete's
        # entries as floats
        self._ad, self._bd = model.a_discrete, model.b_discrete
        self._bd_entries = tuple(model.b_discrete[:, 0].tolist())
        # the integral, and what the controller's kernel (walker.control.tick) writes the CMP
        # and the command into, in place: views of one array (``tick_kernels``' T_* offsets)
        self.state = np.zeros(8)
        self.integral = self.state[0:2]
        self.last_cmp: NDArray[np.float64] | None = None
        self.com_command: NDArray[np.float64] | None = None  # (state, plane): [COM; DCM]
        self.cmp_buffer = self.state[2:4]
        self.command_buffer = self.state[4:8].reshape(2, 2)
        self._start = np.zeros((2, 2))  # command's start (state, plane), filled each tick

    def __deepcopy__(self, memo: dict) -> DcmTracker:
        """A copy whose integral, CMP and command buffers are views of its own ``state`` again
        (a deep copy of a view is an array of its own)."""
        views = (self.integral, self.cmp_buffer, self.command_buffer)
        return copy_with_views(self, memo, self.state, views)

    def feedback(self, err: NDArray[np.float64]) -> NDArray[np.float64]:
        """The LQR's ZMP correction for the error (plane, [COM, DCM]) [m], (2,)."""
        if not self.c.feedback:
            return np.zeros(2)
        z = self._lqr_state  # (plane, 3)
        z[:, :2] = err
        z[:, 2] = self.integral
        # ndarray.dot: the BLAS product @ makes, without np.dot's Python dispatch
        return -z.dot(self._k_t)[:, 0]

    def feedforward(
        self,
        demand: NDArray[np.float64],
        expected: NDArray[np.float64] | None,
        err: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The ZMP demand with ``momentum_feedforward`` of the offset ``expected`` the commanded
        motion makes (None: no prediction), faded out as the DCM error grows.

        The LQR's demand is where the COM's pivot (the CMP) should be. The robot's own motion
        (on the full body mostly the swing leg's: 0.1-0.4 m of ZMP at lift-off and touch-down
        on 0.5 s steps) moves the real pivot off the ZMP by the offset its angular momentum
        makes; the ZMP asked for carries a fraction of the offset the commanded motion makes,
        so that the pivot lands nearer the demand. Not the measured offset: that one also holds
        a push's moment about the COM, and would move the ZMP against every push (lowering the
        push thresholds). It fades out as the DCM error grows over momentum_fade: recovering
        from a push, the ZMP is the feedback's, and the re-planned swing's momentum is no
        forecast (at full strength every re-plan of a pushed walk is a jerk of the swing foot's
        target, and step_adjust_push_120 falls)."""
        c = self.c
        if expected is not None and c.momentum_feedforward > 0.0:
            error = math.hypot(float(err[0, 1]), float(err[1, 1]))
            fade = fade_out(error, *c.momentum_fade)
            if fade > 0.0:
                demand = demand + (c.momentum_feedforward * fade) * expected
        return demand

    def integrate(self, err: NDArray[np.float64], outside: bool) -> None:
        """Integrate the DCM error, conditionally: not while the demand is clipped (no wind-up)."""
        c = self.c
        if c.feedback and c.integrator and not outside:
            # integral += dt * err[:, 1], entry by entry in floats
            integral, dt = self.integral, self.dt
            (_, e0), (_, e1) = err.tolist()
            i0, i1 = integral.tolist()
            integral[0] = i0 + dt * e0
            integral[1] = i1 + dt * e1

    def command(self, est: NDArray[np.float64], cmp_desired: NDArray[np.float64], plan, row: int):
        """Take the desired CMP and return the commanded [COM; DCM] (state, plane) one control
        period ahead.

        With feedback: the LIPM (eq. 3) under the desired CMP, from the previous command pulled
        a fraction ``command_sync`` toward the current estimate. The command keeps its own state
        so that the accelerations it asks for accumulate even though the robot follows with a
        lag, and the pull keeps it from drifting away from the real robot (which would make the
        servos fight the dynamics). Without feedback: the planned COM and DCM, replayed.
        """
        self.last_cmp = cmp_desired
        c = self.c
        if not c.feedback:
            nxt_row = min(row + 1, plan.time.size - 1)
            plan.ensure(nxt_row)
            self.com_command = np.stack([plan.com[nxt_row], plan.dcm[nxt_row]])
            return self.com_command
        # start + command_sync * (est.T - start) in floats, entry by entry as numpy would
        (c0, d0), (c1, d1) = est.tolist()  # (plane, [COM, DCM])
        if self.com_command is None:
            (sc0, sc1), (sd0, sd1) = (c0, c1), (d0, d1)
        else:
            (sc0, sc1), (sd0, sd1) = self.com_command.tolist()  # (state, plane)
        sync = c.command_sync
        start = self._start  # only the product's operand: filled in place
        start[0, 0] = sc0 + sync * (c0 - sc0)
        start[0, 1] = sc1 + sync * (c1 - sc1)
        start[1, 0] = sd0 + sync * (d0 - sd0)
        start[1, 1] = sd1 + sync * (d1 - sd1)
        # Ad start by ndarray.dot (the BLAS product @ makes, with less overhead), plus
        # b_discrete (2, 1) times the CMP as a row (add_column_times_row: the broadcast
        # ``+= b * cmp``'s floats)
        command = self._ad.dot(start)
        add_column_times_row(command, self._bd_entries, cmp_desired)
        self.com_command = command
        return self.com_command


class MomentumPreview:
    """The COM and DCM references' shifts for the ZMP offset the walk's own motion makes
    (``controller.momentum_preview``), per nominal tick, and the nominal phase starts they are
    read against.

    The COM obeys the CMP ``p - o``: with the ZMP on its plan ``p``, an offset ``o`` moves the
    DCM by ``d`` with ``d' = omega (d + o)``, whose bounded solution is
    ``d(t) = -omega int_t^inf exp(-omega (s - t)) o(s) ds``, and the COM by ``e`` with
    ``e' = omega (d - e)`` from ``e = 0`` at the start (each exact for ``o`` constant over a
    tick). Each tick reads the shift of its nominal tick: the same time into the same phase, so
    that a phase that starts early (a touch-down) or lasts longer (step timing) keeps its own
    part of it.
    """

    def __init__(
        self, offsets: NDArray[np.float64], omega: float, dt: float, starts, compiled: bool = False
    ) -> None:
        """``compiled``: run the recursions as a kernel (``tick_kernels.preview_shifts``, the
        same floats), as the full-body loop does: in Python floats they cost about 0.8 ms a
        ten-step walk."""
        o = np.asarray(offsets, dtype=float)
        n = o.shape[0]
        a = math.exp(-omega * dt)
        b = 1.0 - a
        shift = np.zeros((n, 2, 2))
        if compiled:
            from walker.control.tick_kernels import preview_shifts

            o = np.ascontiguousarray(o)
            preview_shifts(o, a, b, shift)
        else:
            _preview_shifts(o, a, b, shift)
        self.shift = shift  # (nominal tick, plane, [COM, DCM]) [m]
        self.offset = o  # the offset planned for, (nominal tick, 2) [m]
        self.starts = list(starts)  # the nominal phase starts

    def nominal_tick(self, tick: int, phase: int, starts: list[int]) -> int:
        """The nominal plan's tick as far into ``phase`` as ``tick`` is under the phase starts
        ``starts`` (the phase's last one at most)."""
        shift, cap = self.nominal_span(phase, starts[phase])
        return min(tick + shift, cap)

    def nominal_span(self, phase: int, first: int) -> tuple[int, int]:
        """``(shift, cap)``: a tick of ``phase``, which starts at tick ``first``, is at the
        nominal plan's ``min(tick + shift, cap)`` (the phase's last nominal tick at most, and the
        preview's last)."""
        nominal = self.starts
        cap = len(self.shift) - 1
        if phase + 1 < len(nominal):
            cap = min(nominal[phase + 1] - 1, cap)
        return nominal[phase] - first, cap


def _preview_shifts(o: NDArray[np.float64], a: float, b: float, shift: NDArray[np.float64]) -> None:
    """``MomentumPreview``'s shifts (zeros, (n, 2, 2)) of the offsets ``o`` (n, 2), filled in
    place with the DCM's recursion (backward from the end) and the COM's (forward from the
    start) at decay ``a`` and gain ``b = 1 - a`` per tick.

    Each plane's recursions in Python floats, the same products and differences as on the
    arrays' entries: a loop of numpy operations on 2-vectors costs ten times as much.
    """
    n = o.shape[0]
    for plane in range(2):
        offset = o[:, plane].tolist()
        dcm = [0.0] * n
        for k in range(n - 2, -1, -1):  # the DCM's, backward from the end
            dcm[k] = a * dcm[k + 1] - b * offset[k]
        com = [0.0] * n
        for k in range(n - 1):  # the COM's, forward from the start
            com[k + 1] = a * com[k] + b * dcm[k]
        shift[:, plane, 1] = dcm
        shift[:, plane, 0] = com

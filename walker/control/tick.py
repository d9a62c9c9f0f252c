"""The controller's per-tick arithmetic as one kernel call (``walker.control.tick_kernels``):
the constants it reads, the support polygon's soles it was last given, and the questions it
asks back answered as the Python units would answer them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.control import tick_kernels as tk
from walker.control.lipm import LipmModel
from walker.control.support import SupportPolygon
from walker.control.tracker import DcmTracker, fade_out

__all__ = ["ControlTick"]

_NOT_ESTIMATING = ~(tk.ESTIMATE | tk.GIVEN)


class ControlTick:
    """Runs ``control_tick`` for a controller: its constants, the dummies of what a tick does
    not have, and the soles (``key``) of the support polygon it was last given.

    Args:
        model: the discrete LIPM.
        k: the LQR gain (1, 3).
        controller: the scenario's ``controller`` section.
        tracker: the DCM tracker whose state (integral, CMP, command) the kernel updates.
    """

    def __init__(self, model: LipmModel, k: NDArray[np.float64], controller, tracker: DcmTracker):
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
        # the soles the polygon was made of: side, left x y z yaw, right x y z yaw (NaN: none)
        self.key = np.full(9, np.nan)
        self.polygon: SupportPolygon | None = None
        # what a tick may not have (never written; writable, as the arrays they stand for)
        self.zeros = np.zeros(2)
        self._zeros_2x2 = np.zeros((2, 2))
        self._no_steady = np.zeros((4, 2, 2))
        self._no_shift = np.zeros((1, 2, 2))
        self._no_offsets = np.zeros((1, 2))
        self._no_edges = np.zeros((0, 3))
        self._no_segments = np.zeros((0, 5))

    def run(self, flags: int, row: int, k: int, est, pair, measurement, offset, plan, preview,
            polygon_for, out: NDArray[np.float64]) -> int:  # fmt: skip
        """One call of ``control_tick`` (and as many again as its questions need).

        Args:
            flags: ESTIMATE (with MEASURED_INPUT) or GIVEN, and/or TRACK.
            row, k: the plan's row; the momentum preview's nominal tick (-1: no preview).
            est: the estimate (plane, [COM, DCM]) [m] with GIVEN, else None.
            pair: the estimator's steady pair with ESTIMATE, else None.
            measurement: the tick's ``Measurement``; ``offset`` its ZMP offset (zeros if None).
            plan, preview: the plan followed, the ``MomentumPreview`` (or None).
            polygon_for: the controller's ``support_polygon`` (called when the soles change).
            out: the tick's block, written.

        Returns:
            Whether the demand is outside the support polygon (with TRACK).
        """
        z, t = self.zeros, self.tracker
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
            edges, segments = self._no_edges, self._no_segments
        else:
            edges, segments = polygon.edge_rows, polygon.segment_rows
        inside, fade = -1, math.nan
        while True:
            code = tk.control_tick(
                flags, row, k, inside, fade, self.cfg, steady, x, est, measurement.com,
                measurement.dcm, zmp, offset, expected, plan.state, plan.zmp, plan.left_foot,
                plan.right_foot, plan.left_yaw, plan.right_yaw, plan.swing_side, shift, planned,
                self.key, edges, segments, t.integral, t.cmp_buffer, t.command_buffer, out,
            )  # fmt: skip
            if code >= 0:
                break
            flags &= _NOT_ESTIMATING  # the estimate is in the block
            if code == tk.NEED_POLYGON:
                polygon = self._take_polygon(polygon_for(row), plan, row)
                edges, segments = polygon.edge_rows, polygon.segment_rows
            elif code == tk.NEED_CONTAINS:
                inside = 1 if polygon.contains(out[tk.DEMAND : tk.DEMAND + 2]) else 0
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

"""The state estimator: one Kalman filter per plane on the LIPM's [COM, DCM] (eq. 3).

Its explicit state is the two filters (filterpy's, their state and covariance), whether each
covariance has converged bit for bit, and the per-tick input and measurement columns it fills
in place. Once both covariances have converged, the state lives in ``x_steady`` and one kernel
(``walker.control.estimator_kernels``) does what filterpy's steady-state calls would; the
filters keep the state and covariance they converged with.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.control.estimator_kernels import (
    STEADY_B,
    STEADY_F,
    STEADY_H,
    STEADY_K,
    steady_predict_correct,
)
from walker.control.lipm import LipmModel
from walker.control.lqg import RepeatInverse, make_kalman_filter

__all__ = ["DcmEstimator"]


class DcmEstimator:
    """The sagittal and lateral Kalman filters of the COM and DCM, driven by the CMP.

    Args:
        model: the discrete LIPM the filters predict with.
        process_noise_std, measurement_noise_std, initial_std: ``controller.*``.
        start: the point both planes' COM and DCM start at [m], (2,).
    """

    def __init__(
        self,
        model: LipmModel,
        process_noise_std: tuple[float, float],
        measurement_noise_std: tuple[float, float],
        start: NDArray[np.float64],
        initial_std: float,
    ) -> None:
        # The two planes' filters run the same covariance recursion: they share one inverse.
        inverse = RepeatInverse()
        self.filters = [
            make_kalman_filter(
                model,
                process_noise_std,
                measurement_noise_std,
                np.array([start[i], start[i]]),
                initial_std,
                inverse,
            )
            for i in range(2)
        ]
        # Per filter: whether its covariance has converged bit for bit (then the steady-state
        # calls take over), and its last posterior covariance's bytes.
        self.steady = [False, False]
        self._posterior: list[bytes | None] = [None, None]
        # the filter input u (1, 1) and measurement z (2, 1) columns, filled in place each tick
        self._u_column = np.zeros((1, 1))
        self._z_column = np.zeros((2, 1))
        # Both planes converged: the state (plane, [COM, DCM]) the steady kernel updates in
        # place, and its constants (F, H, B, the two gains K); None during the transient.
        self.x_steady: NDArray[np.float64] | None = None
        self._steady_constants: NDArray[np.float64] | None = None

    def update(
        self,
        com: NDArray[np.float64],
        dcm: NDArray[np.float64],
        u_prev: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """Predict with the CMP ``u_prev`` that drove the COM over the last period (None: the
        first tick, no prediction), correct with the measured ``com`` and ``dcm``. Returns the
        estimate (plane, [COM, DCM]), a new array."""
        est = np.empty((2, 2))
        if u_prev is not None and (self.x_steady is not None or self._start_steady()):
            steady_predict_correct(self._steady_constants, self.x_steady, u_prev, com, dcm, est)
            return est
        u_column, z_column = self._u_column, self._z_column
        steady, posteriors = self.steady, self._posterior
        for i, kf in enumerate(self.filters):
            z_column[0, 0] = com[i]
            z_column[1, 0] = dcm[i]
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
        return est

    def _start_steady(self) -> bool:
        """Hand both planes to the steady-state kernel once both covariances have converged:
        their state into ``x_steady``, their F, H, B and gains K into its constants. Returns
        whether it did."""
        if not all(self.steady):
            return False
        first, second = self.filters
        m = np.zeros((5, 2, 2))
        m[STEADY_F] = first.F
        m[STEADY_H] = first.H
        m[STEADY_B, :, 0] = first.B[:, 0]
        m[STEADY_K] = first.K
        m[STEADY_K + 1] = second.K
        if not (np.array_equal(first.F, second.F) and np.array_equal(first.H, second.H)):
            return False  # the kernel assumes one model for both planes
        if not np.array_equal(first.B, second.B):
            return False
        self._steady_constants = m
        self.x_steady = np.array([first.x[:, 0], second.x[:, 0]])
        return True

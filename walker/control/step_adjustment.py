"""Online footstep adjustment from the predicted end-of-step DCM (eq. 11)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["predict_end_of_step_dcm", "landing_offset"]


def predict_end_of_step_dcm(
    dcm: NDArray[np.float64], zmp: NDArray[np.float64], time_left: float, omega: float
) -> NDArray[np.float64]:
    """eq. (11): zeta(T) = p + (zeta_t - p) exp(omega (T - t)) with the ZMP held at ``zmp``."""
    return zmp + (dcm - zmp) * np.exp(omega * time_left)


def landing_offset(
    dcm_error: NDArray[np.float64],
    margin: float,
    slope: float,
    max_offset: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Per-plane landing offset: ``slope`` times the error beyond ``margin``, saturated.

    Zero inside the compliance margin; beyond it, slope * (|e| - margin) in the direction of e;
    clipped to +-max_offset (the leg's reach) [m].
    """
    excess = np.maximum(np.abs(dcm_error) - margin, 0.0)
    return np.clip(np.sign(dcm_error) * slope * excess, -max_offset, max_offset)

"""Online footstep adjustment from the predicted end-of-step DCM (eq. 11)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["predict_end_of_step_dcm", "residual_dcm_error", "landing_offset"]


def predict_end_of_step_dcm(
    dcm: NDArray[np.float64], zmp: NDArray[np.float64], time_left: float, omega: float
) -> NDArray[np.float64]:
    """eq. (11): zeta(T) = p + (zeta_t - p) exp(omega (T - t)) with the ZMP held at ``zmp``."""
    return zmp + (dcm - zmp) * np.exp(omega * time_left)


def residual_dcm_error(
    dcm_error: NDArray[np.float64], ankle_reach: NDArray[np.float64], time_left: float, omega: float
) -> NDArray[np.float64]:
    """The DCM error left at the end of the step if the ZMP does its best inside the foot.

    The error e = zeta - zeta_ref obeys de/dt = omega (e - dp), with dp the ZMP's offset from the
    reference, |dp| <= ankle_reach. An error within the reach can be driven back (nothing is
    left); beyond it, the part the ankle cannot hold grows as exp(omega (T - t)), per plane.
    """
    excess = np.maximum(np.abs(dcm_error) - ankle_reach, 0.0)
    grown = np.where(excess > 0, ankle_reach + excess * np.exp(omega * time_left), 0.0)
    return np.sign(dcm_error) * grown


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

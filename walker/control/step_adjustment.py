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
    dcm_error: NDArray[np.float64],
    ankle_reach: NDArray[np.float64],
    time_left: float,
    omega: float,
    engaged: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """The DCM error left at the end of the step if the ZMP does its best inside the foot.

    The error e = zeta - zeta_ref obeys de/dt = omega (e - dp), with dp the ZMP's offset from the
    reference, |dp| <= r (``ankle_reach``), per plane. The ZMP at the edge on the error's side,
    dp = r sign(e), shrinks |e| fastest; from |e| = e0 that leaves

        |e(T)| = max(0, r + (e0 - r) exp(omega T))

    at the end of the step, T = ``time_left``: r if e0 = r (held at the edge), beyond r the
    excess grown, and less than r inside it (nothing if e0 <= r (1 - exp(-omega T))).

    An error inside the reach counts as nothing left until the plane is ``engaged`` (its error
    has been beyond the reach in this step: the caller keeps the flag); from then on the
    continuous form above holds. Without the latch an error riding the foot's edge, as the LQG
    holds one, would flip the landing offset tick by tick between 0 and its full value
    (centimetres within a few milliseconds); with the continuous form always, errors the ankle
    would absorb would move every later step and the walk would wander off (lowering a fifth of
    the step-adjustment push map's cells). See docs/step-adjustment.md.
    """
    magnitude = np.abs(dcm_error)
    left = np.maximum(ankle_reach + (magnitude - ankle_reach) * np.exp(omega * time_left), 0.0)
    active = magnitude > ankle_reach
    if engaged is not None:
        active = active | engaged
    return np.sign(dcm_error) * np.where(active, left, 0.0)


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

"""DCM planner (eq. 2): zeta = x + xdot / omega, from the analytic COM and its analytic derivative."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["dcm_from_com"]


def dcm_from_com(
    com_position: NDArray[np.float64], com_velocity: NDArray[np.float64], omega: float
) -> NDArray[np.float64]:
    """eq. (2): the divergent component of motion [m]."""
    return com_position + com_velocity / omega

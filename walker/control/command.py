"""What the walking controller is told each tick (``Measurement``) and what it asks of the robot
(``Command``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from walker.walking_state import from_swing_side

__all__ = ["Measurement", "Command", "NO_SHIFT", "NOT_CLIPPED"]

# the demand's excess over the support polygon when it is inside it (read only)
NOT_CLIPPED = np.zeros(2)
NOT_CLIPPED.setflags(write=False)
NO_SHIFT = np.zeros(2)  # a reference not shifted by a momentum preview (read only)
NO_SHIFT.setflags(write=False)


@dataclass(frozen=True)
class Measurement:
    """What the controller is told each tick (both planes, world frame)."""

    com: NDArray[np.float64]  # measured COM position [m], (2,)
    dcm: NDArray[np.float64]  # measured DCM [m], (2,)
    zmp: NDArray[np.float64] | None = None  # ZMP measured over the last control period [m]
    # ZMP minus CMP from the centroidal angular momentum the LIPM ignores (0 for a LIPM) [m]
    zmp_offset: NDArray[np.float64] | None = None
    # the same offset that the robot's commanded motion will make next (None: no prediction) [m]
    zmp_offset_expected: NDArray[np.float64] | None = None
    # the feet's measured vertical forces (left, right) [N], None where nothing measures them
    foot_force: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Command:
    """What the controller asks of the robot for the next control period."""

    tick: int
    time: float  # [s]
    phase: int
    zmp_reference: NDArray[np.float64]  # planned ZMP [m]
    zmp_demand: NDArray[np.float64]  # reference + LQR output, unconstrained [m]
    zmp_desired: NDArray[np.float64]  # demand kept inside the support polygon [m]
    com_reference: NDArray[np.float64]
    dcm_reference: NDArray[np.float64]
    com_estimate: NDArray[np.float64]
    dcm_estimate: NDArray[np.float64]
    com_desired: NDArray[np.float64]  # COM one control period ahead under zmp_desired [m]
    com_velocity_desired: NDArray[np.float64]  # [m/s]
    left_foot: NDArray[np.float64]  # sole centre target [m], (3,)
    right_foot: NDArray[np.float64]
    swing_side: int  # LEFT, RIGHT or 0
    demand_outside_support: bool
    adjusted: bool  # the footsteps changed this tick
    left_foot_yaw: float = 0.0  # sole heading target [rad], counter-clockwise from world x
    right_foot_yaw: float = 0.0
    heading: float = 0.0  # base heading target (``Plan.heading``) [rad]
    # the DCM reference's shift for the planned motion's own ZMP offset (momentum_preview) [m]
    dcm_preview: NDArray[np.float64] = field(default_factory=lambda: NO_SHIFT)
    # the walking phase (``walker.walking_state`` codes); None: the one ``swing_side`` implies
    # (a stance, or double support)
    walking_state: int | None = None

    def __post_init__(self) -> None:
        if self.walking_state is None:
            object.__setattr__(self, "walking_state", from_swing_side(self.swing_side))

"""The small interface every simulation backend implements."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from walker.control import Command
from walker.planning import Plan
from walker.sim.push import PushSchedule

__all__ = ["TrueState", "Backend"]


@dataclass(frozen=True)
class TrueState:
    """The simulated robot's real state, both planes (world frame)."""

    com: NDArray[np.float64]  # [m], (2,)
    com_velocity: NDArray[np.float64]  # [m/s], (2,)
    zmp: NDArray[np.float64]  # ZMP acting over the last control period [m], (2,)
    left_foot: NDArray[np.float64]  # sole centre [m], (3,)
    right_foot: NDArray[np.float64]
    # ZMP minus CMP: what the centroidal angular momentum adds to the ZMP (0 for a LIPM) [m], (2,)
    zmp_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    left_foot_yaw: float = 0.0  # sole heading, counter-clockwise from world x [rad]
    right_foot_yaw: float = 0.0
    heading: float = 0.0  # the base's heading [rad]


class Backend(Protocol):
    """reset, step, measure: nothing else. The closed loop lives in walker.runner."""

    name: str

    def reset(self) -> None: ...

    def step(self, command: Command, pushes: PushSchedule) -> None:
        """Advance one control period under ``command``, applying the pushes it spans."""

    def measure(self) -> TrueState: ...

    def expected_zmp_offset(self) -> NDArray[np.float64] | None:
        """ZMP minus CMP that the robot's own commanded motion will add over the next period
        (the angular momentum of the joints' motion the controller does not plan), or None
        where there is none (a LIPM)."""

    def predicted_zmp_offsets(self, plan: Plan) -> NDArray[np.float64] | None:
        """The same offset that the plan's motion will make, one row per plan row, predicted
        before the walk (``controller.momentum_preview``), or None where there is none."""

    def foot_forces(self) -> NDArray[np.float64] | None:
        """The feet's vertical forces (left, right) as the robot's force sensors read them
        after the last step [N], or None where nothing measures them (a LIPM)."""

    def failure(self) -> tuple[str, str] | None:
        """(status, reason) once the robot has fallen or the simulation diverged, else None."""

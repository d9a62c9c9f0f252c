"""Push schedules, counted in whole physics steps so that the impulse is exactly F * n * dt."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from walker.scenario import Push

__all__ = ["PushWindow", "PushSchedule"]


@dataclass(frozen=True)
class PushWindow:
    first_step: int  # physics step index where the force starts
    n_steps: int  # number of physics steps it lasts
    force: NDArray[np.float64]  # world frame [N], (3,)
    point: str
    dt: float  # physics step [s]

    @property
    def time(self) -> float:
        return self.first_step * self.dt

    @property
    def duration(self) -> float:
        return self.n_steps * self.dt

    @property
    def impulse(self) -> NDArray[np.float64]:
        """Applied impulse [N s], (3,)."""
        return self.force * self.n_steps * self.dt


class PushSchedule:
    """The force acting at each physics step."""

    def __init__(self, pushes: tuple[Push, ...], physics_dt: float) -> None:
        self.windows = tuple(
            PushWindow(
                int(round(p.time / physics_dt)),
                max(1, int(round(p.duration / physics_dt))),
                np.asarray(p.force, dtype=float),
                p.point,
                physics_dt,
            )
            for p in pushes
        )

    def acts_during(self, first_step: int, n_steps: int) -> bool:
        """Whether any push acts during physics steps ``first_step .. first_step + n_steps - 1``.

        Lets a caller skip the per-step sums over a control period no push touches (most of them):
        there ``force_at`` is exactly zero.
        """
        end = first_step + n_steps
        return any(
            w.first_step < end and first_step < w.first_step + w.n_steps for w in self.windows
        )

    def force_at(self, step: int) -> NDArray[np.float64]:
        """Total push force during physics step ``step`` [N], (3,)."""
        f = np.zeros(3)
        for w in self.windows:
            if w.first_step <= step < w.first_step + w.n_steps:
                f += w.force
        return f

    def active(self, step: int) -> list[PushWindow]:
        return [w for w in self.windows if w.first_step <= step < w.first_step + w.n_steps]

    def summary(self) -> list[dict]:
        return [
            {
                "time_s": w.time,
                "duration_s": w.duration,
                "force_n": w.force.tolist(),
                "point": w.point,
                "impulse_ns": w.impulse.tolist(),
            }
            for w in self.windows
        ]

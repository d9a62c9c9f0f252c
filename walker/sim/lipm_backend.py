"""The reduced-model backend: the true LIPM with its own COM height, pushed by F / m.

The feet are kinematic (they are where the command puts them, turned as it turns them, and the
base heading is the commanded one); the ZMP is the commanded one.
Fall criterion: the COM strays more than ``simulation.fall_com_error`` from its reference, which
for an unstable LIPM means the DCM error has grown past recovery (it grows as exp(omega t)).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.control import Command
from walker.control.controller import NO_ZMP_OFFSET
from walker.control.lipm import exact_expm, omega_for_height
from walker.interfaces import PushSchedule, TrueState, frozen_from
from walker.planning import Plan
from walker.scenario import Scenario

__all__ = ["LipmBackend"]


class LipmBackend:
    """x'' = omega_true^2 (x - p) + F / m per plane, integrated exactly: over a whole control
    period while the ZMP is held and no push acts, else at each physics step."""

    name = "lipm"

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.omega = omega_for_height(scenario.robot.com_height)
        self.dt = scenario.simulation.dt
        self.substeps = int(round(scenario.controller.control_dt / self.dt))
        w2 = self.omega**2
        # state [x, v]; inputs [p, a]: exact ZOH discretisation
        big = np.zeros((4, 4))
        big[:2, :2] = [[0.0, 1.0], [w2, 0.0]]
        big[1, 2] = -w2
        big[1, 3] = 1.0
        phi = exact_expm(big * self.dt)
        self._ad = phi[:2, :2]  # one physics step's
        self._bd = phi[:2, 2:4]
        # A pushed period's physics steps multiply by the transposed views, with the input
        # matrix (plane, [p, a]) filled in place.
        self._ad_t = self._ad.T
        self._bd_t = self._bd.T
        self._u = np.zeros((2, 2))
        # A period no push acts in holds the ZMP: its exact ZOH discretisation over the
        # physics steps' whole span (the same plant, in one product). The state is kept as
        # (plane, [pos, vel, p]) with the period's ZMP in its last column, so that one product
        # by [[Ad^T, 0], [Bp^T, 1]] (Bp the ZMP's column) gives the next state (its last
        # column the ZMP again, rewritten by the next period's).
        period = exact_expm(big * (self.substeps * self.dt))
        tick = np.zeros((3, 3))
        tick[:2, :2] = period[:2, :2].T
        tick[2, :2] = period[:2, 2]
        tick[2, 2] = 1.0
        self._period = tick
        self._fall = scenario.simulation.fall_com_error  # [m]
        self.reset()

    def reset(self) -> None:
        # the COM starts at rest over the feet midpoint (the origin)
        self._x = np.zeros((2, 3))  # (plane, [pos, vel, the last period's ZMP])
        self._step = 0
        self._zmp = np.zeros(2)
        self._left = np.array([0.0, 0.5 * self.scenario.gait.step_width, 0.0])
        self._right = np.array([0.0, -0.5 * self.scenario.gait.step_width, 0.0])
        self._yaws = (0.0, 0.0, 0.0)  # left sole, right sole, base [rad]
        self._failure: tuple[str, str] | None = None
        self._com_ref = np.zeros(2)

    def step(self, command: Command, pushes: PushSchedule) -> None:
        p = command.zmp_desired
        # The new state is a new array (measure hands out views of it, never written after
        # but for its ZMP column, which no view shows); ndarray.dot is the BLAS product
        # np.dot and @ make, without np.dot's Python dispatch.
        x = self._x
        if pushes.acts_during(self._step, self.substeps):
            x = self._pushed_period(x, p, pushes)
        else:
            x[:, 2] = p
            x = x.dot(self._period)
        self._x = x
        self._step += self.substeps
        # A command's arrays are never written once it is made (the plan's rows it hands out are
        # sampled once): measure hands them out as they are, uncopied.
        self._zmp = p
        self._left = command.left_foot
        self._right = command.right_foot
        self._yaws = (command.left_foot_yaw, command.right_foot_yaw, command.heading)
        self._com_ref = ref = command.com_reference
        (x0, v0, _), (x1, v1, _) = x.tolist()
        total = x0 + v0 + x1 + v1
        if total - total != 0.0:  # an entry is not finite (or their sum overflowed)
            self._check_failure(x0, v0, x1, v1, ref)
        else:
            r0, r1 = ref.tolist()
            if abs(x0 - r0) > self._fall or abs(x1 - r1) > self._fall:
                self._check_failure(x0, v0, x1, v1, ref)

    def _pushed_period(
        self, state: NDArray[np.float64], p: NDArray[np.float64], pushes: PushSchedule
    ) -> NDArray[np.float64]:
        """The state (plane, [pos, vel, p]) after a control period a push acts in: the exact
        step at each physics step, under the ZMP ``p`` [m] (2,) and the push's acceleration
        F / m of that step; a new array."""
        u = self._u  # (plane, [p, a])
        u[:, 0] = p
        x, ad_t, bd_t = state[:, :2], self._ad_t, self._bd_t
        mass = self.scenario.robot.mass
        for i in range(self.substeps):
            u[:, 1] = pushes.force_at(self._step + i)[:2] / mass
            x = x.dot(ad_t)
            x += u.dot(bd_t)
        after = np.empty((2, 3))
        after[:, :2] = x
        after[:, 2] = p
        return after

    def _check_failure(self, x0: float, v0: float, x1: float, v1: float, ref) -> None:
        """Set the failure the state after a step means: not finite, or the COM [m] (x0, x1)
        more than ``simulation.fall_com_error`` from its reference ``ref`` [m] (2,)."""
        fall = self._fall
        r0, r1 = ref.tolist()
        if not (
            math.isfinite(x0) and math.isfinite(v0) and math.isfinite(x1) and math.isfinite(v1)
        ):
            self._failure = ("diverged", "state is not finite")
        elif max(abs(x0 - r0), abs(x1 - r1)) > fall:
            self._failure = ("fell", f"COM more than {fall} m from its reference")

    def expected_zmp_offset(self) -> None:
        return None  # a point mass has no angular momentum

    def predicted_zmp_offsets(self, plan: Plan) -> None:
        return None  # nor does the plan's motion

    def foot_forces(self) -> None:
        return None  # a point mass has no feet to measure

    def measure(self) -> TrueState:
        # Views of what the last step made: its state (a new array each step, never written
        # once made), the command's ZMP and feet; a point mass's ZMP offset is none.
        x = self._x  # (plane, [position, velocity])
        left_yaw, right_yaw, heading = self._yaws
        return frozen_from(
            TrueState,
            {
                "com": x[:, 0],
                "com_velocity": x[:, 1],
                "zmp": self._zmp,
                "left_foot": self._left,
                "right_foot": self._right,
                "zmp_offset": NO_ZMP_OFFSET,
                "left_foot_yaw": left_yaw,
                "right_foot_yaw": right_yaw,
                "heading": heading,
            },
        )

    def failure(self) -> tuple[str, str] | None:
        return self._failure

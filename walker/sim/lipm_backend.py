"""The reduced-model backend: the true LIPM with its own COM height, pushed by F / m.

The feet are kinematic (they are where the command puts them, turned as it turns them, and the
base heading is the commanded one); the ZMP is the commanded one.
Fall criterion: the COM strays more than ``simulation.fall_com_error`` from its reference, which
for an unstable LIPM means the DCM error has grown past recovery (it grows as exp(omega t)).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from walker.control import Command
from walker.control.lipm import omega_for_height
from walker.interfaces import PushSchedule, TrueState
from walker.planning import Plan
from walker.scenario import Scenario
from walker.sim.lipm_kernels import lipm_steps

__all__ = ["LipmBackend"]


class LipmBackend:
    """x'' = omega_true^2 (x - p) + F / m per plane, integrated exactly at the physics step."""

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
        phi = expm(big * self.dt)
        self._ad = phi[:2, :2]
        self._bd = phi[:2, 2:4]
        # The transposed matrices the update multiplies by (``walker.sim.lipm_kernels``), and the
        # push's acceleration per physics step of a period (plane): zero unless a push acts.
        self._ad_t = self._ad.T
        self._bd_t = self._bd.T
        self._no_push = np.zeros((self.substeps, 2))  # never written (writable: one kernel type)
        self._accel = np.zeros((self.substeps, 2))
        self.reset()

    def reset(self) -> None:
        start = np.zeros(2)  # the COM starts at rest over the feet midpoint (the origin)
        self._x = np.zeros((2, 2))  # (plane, [pos, vel])
        self._x[:, 0] = start
        self._step = 0
        self._zmp = start.copy()
        self._left = np.array([0.0, 0.5 * self.scenario.gait.step_width, 0.0])
        self._right = np.array([0.0, -0.5 * self.scenario.gait.step_width, 0.0])
        self._yaws = (0.0, 0.0, 0.0)  # left sole, right sole, base [rad]
        self._failure: tuple[str, str] | None = None
        self._com_ref = start.copy()

    def step(self, command: Command, pushes: PushSchedule) -> None:
        p = command.zmp_desired
        accel = self._no_push
        if pushes.acts_during(self._step, self.substeps):
            accel, mass = self._accel, self.scenario.robot.mass
            for i in range(self.substeps):
                accel[i] = pushes.force_at(self._step + i)[:2] / mass
        x = self._x
        finite = lipm_steps(x, self._ad_t, self._bd_t, p, accel)
        self._step += self.substeps
        # private copies: measure hands these out as they are
        self._zmp = p.copy()
        self._left = command.left_foot.copy()
        self._right = command.right_foot.copy()
        self._yaws = (command.left_foot_yaw, command.right_foot_yaw, command.heading)
        self._com_ref = ref = command.com_reference
        fall = self.scenario.simulation.fall_com_error
        if not finite:
            self._failure = ("diverged", "state is not finite")
        elif max(abs(float(x[0, 0]) - float(ref[0])), abs(float(x[1, 0]) - float(ref[1]))) > fall:
            self._failure = ("fell", f"COM more than {fall} m from its reference")

    def expected_zmp_offset(self) -> None:
        return None  # a point mass has no angular momentum

    def predicted_zmp_offsets(self, plan: Plan) -> None:
        return None  # nor does the plan's motion

    def foot_forces(self) -> None:
        return None  # a point mass has no feet to measure

    def measure(self) -> TrueState:
        # The state is copied (the kernel updates it in place); the ZMP and the feet are the
        # backend's own copies, replaced (never written) by the next step.
        x = self._x
        return TrueState(
            x[:, 0].copy(),
            x[:, 1].copy(),
            self._zmp,
            self._left,
            self._right,
            np.zeros(2),
            *self._yaws,
        )

    def failure(self) -> tuple[str, str] | None:
        return self._failure

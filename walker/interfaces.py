"""The interfaces between the layers: what a backend and a robot take and give.

The controller and the runner talk to a backend (``Backend``: reset, step, measure); the
full-body backend talks to a robot (``Robot``: the stabilizer's joint commands in, sensor
readings out). Both sides import these types from here, so the simulation (``walker.sim``) and
the full-body layers (``walker.fullbody``) never import each other. This module imports no
other part of walker at run time (the annotations name the controller's ``Command``, the
planner's ``Plan``, the scenario's ``Push`` and the robot model only for type checkers).

A robot (the MuJoCo simulation, or hardware) describes itself once (``RobotDescription``), then
every control tick hands over what its sensors say (``SensorReadings``) and takes one joint
command (``JointCommand``) that it holds until the next tick. Nothing here imports MuJoCo: the
simulator is one implementation of ``Robot``.

The joint command is a joint impedance with a torque feed-forward, as many robots expose it,
on a target the robot ramps over the control period::

    tau_j(t) = kp_j (q_des_j + qd_des_j (t - t0) - q_j) + kd_j (qd_des_j - qd_j) + tau_ff_j

A stiff position servo is ``kp`` large and ``tau_ff`` zero; a torque source is ``kp = kd = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from walker.control import Command
    from walker.planning import Plan
    from walker.robot_model import Joint, RobotModel
    from walker.scenario import Push

__all__ = [
    "Backend",
    "FootDescription",
    "JointCommand",
    "MOTOR_IMPEDANCE_HZ",
    "PushSchedule",
    "PushWindow",
    "Robot",
    "RobotDescription",
    "SensorReadings",
    "TRUE_STATE_SIZE",
    "TrueState",
    "frozen_from",
    "true_state_of",
    "joint_stiffness",
]


_T = TypeVar("_T")


def frozen_from(cls: type[_T], fields: dict) -> _T:
    """An instance of the frozen dataclass ``cls`` whose ``__dict__`` is ``fields``, a dict the
    caller has made (a literal of every field of ``cls``, owned by nobody else), as its
    ``__init__`` would make it but for ``__post_init__`` (the caller gives what that would derive).

    A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (about
    0.1 us a field); the per-tick records (``TrueState``, ``SensorReadings``, the controller's
    ``Measurement`` and ``Command``) are made this way. A dict literal, not keywords: a call with
    twenty keywords costs about twice the literal of them.
    """
    instance = _new(cls)
    _setattr(instance, "__dict__", fields)
    return instance


# bound once: each is a global lookup per call instead of an attribute chain
_new, _setattr = object.__new__, object.__setattr__


# -- what every backend measures and takes ---------------------------------------------------------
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


# A ``TrueState`` packed in one float array, its fields in order from the array's start: the
# offsets of each field (``true_state_of``; a backend that keeps its state so hands out views of
# it, and the runner's compiled log reads the array whole)
TS_COM, TS_COM_VELOCITY, TS_ZMP, TS_LEFT_FOOT, TS_RIGHT_FOOT, TS_ZMP_OFFSET = 0, 2, 4, 6, 9, 12
TS_LEFT_YAW, TS_RIGHT_YAW, TS_HEADING = 14, 15, 16
TRUE_STATE_SIZE = 17


def true_state_of(block: NDArray[np.float64]) -> TrueState:
    """The ``TrueState`` packed in ``block``'s first ``TRUE_STATE_SIZE`` floats (the fields in
    order; the block may go on with other numbers): its arrays are views of ``block``, its
    headings the floats it holds now."""
    left_yaw, right_yaw, heading = block[TS_LEFT_YAW:TRUE_STATE_SIZE].tolist()
    return frozen_from(  # every field: without the frozen dataclass's __setattr__s
        TrueState,
        {
            "com": block[0:2], "com_velocity": block[2:4], "zmp": block[4:6],
            "left_foot": block[6:9], "right_foot": block[9:12], "zmp_offset": block[12:14],
            "left_foot_yaw": left_yaw, "right_foot_yaw": right_yaw, "heading": heading,
        },
    )  # fmt: skip


# -- pushes: counted in whole physics steps, so that the impulse is exactly F * n * dt -------------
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
        for w in self.windows:
            if w.first_step < end and first_step < w.first_step + w.n_steps:
                return True
        return False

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


class Backend(Protocol):
    """reset, step, measure: nothing else. The closed loop lives in walker.runner."""

    name: str

    def reset(self) -> None:
        """Back to t = 0: the robot standing still in its initial stance."""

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


# -- the robot the full-body stabilizer drives ---------------------------------------------------
@dataclass(frozen=True)
class FootDescription:
    """One foot, as the model file states it.

    Attributes:
        side: +1 left, -1 right (the footstep planner's LEFT/RIGHT).
        sole_frame: the site at the sole centre, on the floor when the foot is flat.
        ankle_frame: the site at the ankle joints' intersection.
        ankle_joints: indices into ``RobotDescription.joint_names`` of the joints between the
            shank and the foot (pitch and roll), nearest the foot last.
        leg_joints: indices of every joint from the base to the foot (hips, knee, ankles),
            nearest the base first.
        sole_half_length: half the sole's length along the foot's x axis [m].
        sole_half_width: half the sole's width along its y axis [m].
    """

    side: int
    sole_frame: str
    ankle_frame: str
    ankle_joints: tuple[int, ...]
    leg_joints: tuple[int, ...]
    sole_half_length: float
    sole_half_width: float


# A torque motor has no stiffness of its own: walker gives its joint an impedance whose natural
# frequency on the joint's inertia at home is MOTOR_IMPEDANCE_HZ (the stabilizer damps it to
# StabilizerGains.servo_damping_ratio of critical, as it damps a servo), and the stabilizer's
# inverse dynamics carry the load, as they do on a servo.
MOTOR_IMPEDANCE_HZ = 10.0


def joint_stiffness(joint: Joint) -> float:
    """A joint's position gain [N m / rad]: its servo's ``kp``; for a motor, walker's impedance
    ``(2 pi MOTOR_IMPEDANCE_HZ)^2 I`` on the joint's inertia ``I`` at home."""
    if joint.actuator.kind == "motor":
        return (2.0 * math.pi * MOTOR_IMPEDANCE_HZ) ** 2 * joint.inertia
    return joint.actuator.kp


@dataclass(frozen=True)
class RobotDescription:
    """Facts about the robot, read from its model file (never constants of one biped).

    Attributes:
        joint_names: the actuated joints, in command order.
        feet: (left, right).
        mass: total mass [kg] (the model's; a payload the controller does not know of excluded).
        joint_kp: the actuators' position gains [N m / rad], ``joint_names`` order.
        joint_kd: their damping gains [N m s / rad].
        joint_armature: reflected rotor inertia of each joint [kg m^2].
        joint_lower: lower joint limits [rad].
        joint_upper: upper joint limits [rad].
        torque_limit: the actuators' torque bound [N m].
        joint_inertia: what each joint moves at home, base held [kg m^2].
        leg_length: hip to ankle with the knee straight, the shorter leg's [m].
        com_height: the COM above the soles at home, to 0.1 mm [m].
        posture_joints: indices of the joints outside the legs (waist, arms, head).
        drive: ``"impedance"`` (the drives take every command's gains) or ``"servo"`` (the
            actuators keep the model's: a servo is sent its reference, a motor its torque).
    """

    joint_names: tuple[str, ...]
    feet: tuple[FootDescription, FootDescription]
    mass: float
    joint_kp: NDArray[np.float64]
    joint_kd: NDArray[np.float64]
    joint_armature: NDArray[np.float64]
    joint_lower: NDArray[np.float64]
    joint_upper: NDArray[np.float64]
    torque_limit: NDArray[np.float64]
    joint_inertia: NDArray[np.float64] | None = None
    leg_length: float = 0.9
    com_height: float = 1.0
    posture_joints: tuple[int, ...] = ()
    drive: str = "impedance"

    @classmethod
    def from_model(cls, robot: RobotModel) -> RobotDescription:
        """The description of a robot read from its MJCF (``walker.robot_model``)."""
        feet = tuple(
            FootDescription(
                side=f.sign,
                sole_frame=f.sole_frame,
                ankle_frame=f.ankle_frame,
                ankle_joints=robot.indices(f.ankle_joints),
                leg_joints=robot.indices(f.leg_joints),
                sole_half_length=f.half_length,
                sole_half_width=f.half_width,
            )
            for f in robot.feet
        )
        joints = robot.joints
        return cls(
            joint_names=robot.joint_names,
            feet=(feet[0], feet[1]),
            mass=robot.mass_exact,
            joint_kp=np.array([joint_stiffness(j) for j in joints]),
            joint_kd=np.array([j.actuator.kv for j in joints]),
            joint_armature=np.array([j.armature for j in joints]),
            joint_lower=np.array([j.lower for j in joints]),
            joint_upper=np.array([j.upper for j in joints]),
            torque_limit=np.array([j.actuator.torque_limit for j in joints]),
            joint_inertia=np.array([j.inertia for j in joints]),
            leg_length=robot.leg_length,
            com_height=robot.com_height,
            posture_joints=robot.indices(robot.posture_joints),
            drive=robot.drive,
        )


@dataclass(frozen=True)
class SensorReadings:
    """What the robot's sensors say at the start of a control tick (world frame unless noted).

    Attributes:
        time: [s]
        joint_positions: encoders [rad], ``joint_names`` order.
        joint_velocities: [rad/s].
        base_position: the base (pelvis) position from the state estimator (leg odometry) [m].
        base_orientation: base to world rotation from the IMU (3, 3).
        base_angular_velocity: IMU gyro, base frame [rad/s].
        foot_force: each foot's ground reaction force from its force/torque sensor [N], (2, 3).
        foot_moment: its moment about the sole frame's origin [N m], (2, 3).
    """

    time: float
    joint_positions: NDArray[np.float64]
    joint_velocities: NDArray[np.float64]
    base_position: NDArray[np.float64]
    base_orientation: NDArray[np.float64]
    base_angular_velocity: NDArray[np.float64]
    foot_force: NDArray[np.float64]
    foot_moment: NDArray[np.float64]


@dataclass(frozen=True)
class JointCommand:
    """One tick's joint impedance command (``RobotDescription.joint_names`` order).

    Attributes:
        q_des: the target at the start of the period [rad]
        qd_des: its velocity over the period [rad/s]
        kp: [N m / rad]
        kd: [N m s / rad]
        tau_ff: [N m]
    """

    q_des: NDArray[np.float64]
    qd_des: NDArray[np.float64]
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    tau_ff: NDArray[np.float64]


class Robot(Protocol):
    """A robot the stabilizer can drive: the simulator plays it, it never decides how to balance."""

    name: str
    description: RobotDescription
    control_dt: float  # [s]

    def reset(
        self,
        base_position: NDArray[np.float64] | None = None,
        base_quaternion_wxyz: NDArray[np.float64] | None = None,
        joint_positions: NDArray[np.float64] | None = None,
        joint_torques: NDArray[np.float64] | None = None,
    ) -> None:
        """Stand still in the given stance, holding ``joint_torques`` [N m] by feed-forward,
        ready for the first command; time restarts at 0.

        ``walker.fullbody.backend.FullBodyBackend.reset`` passes all four: the base position
        [m] (3,), its orientation as a unit quaternion (w, x, y, z), the joint angles [rad] in
        ``description.joint_names`` order, and the torques standing needs, or None where the
        joints' own stiffness holds the stance. Each one left None is the model's home
        posture's (or no feed-forward)."""

    def sensors(self) -> SensorReadings: ...

    def apply(self, command: JointCommand) -> None:
        """Hold ``command`` over the next control period."""

    def advance(self, pushes: PushSchedule) -> None:
        """Advance one control period, applying the pushes it spans."""

    def foot_forces(self) -> NDArray[np.float64]:
        """The feet's vertical forces (left, right) the force sensors read now [N], (2,)."""

    def truth(self) -> TrueState:
        """The real state, for logging and the runner's noisy measurements."""

    def failure(self) -> tuple[str, str] | None:
        """(status, reason) once the robot has fallen or the simulation diverged."""

    @property
    def qpos(self) -> NDArray[np.float64]: ...

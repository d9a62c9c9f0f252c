"""The robot's MuJoCo model as walker simulates it: built once, before the walk.

``build_model`` compiles the robot's own file (``walker.robot_model.make_spec``: with walker's
ground plane when it has no floor, and sites at the sole and ankle frames) at walker's
``simulation.dt``, with a head payload where the scenario's ``robot.com_height`` is above the
model's (the controller and the IK never hear of it), and, for an ``impedance`` drive, each
actuator made a servo on a target MuJoCo ramps (``walker.sim.mujoco_backend`` says why).
``walker.sim.mujoco_backend.MujocoRobot`` then plays the robot on it, tick by tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from walker.errors import ModelError
from walker.interfaces import RobotDescription
from walker.robot_model import RobotModel, make_spec

if TYPE_CHECKING:
    from walker.scenario import Scenario

__all__ = [
    "PAYLOAD_HEIGHT",
    "ServoActuators",
    "SimulatedModel",
    "build_model",
    "compile_robot",
    "reset_home",
    "root_body",
]

PAYLOAD_HEIGHT = 1.6  # of the model's COM height above the floor: a load carried on the head
PAYLOAD_TOLERANCE = 0.005  # [m]: robot.com_height this close to the model's means no payload
MODEL_TOLERANCE = 1e-9  # robot.mass / foot sizes this close to the model's are the model's


def _payload_mass(robot_mass: float, robot_com: float, target_com: float, top: float) -> float:
    """Mass at ``top`` that lifts the whole-body COM from robot_com to target_com [kg]."""
    if abs(target_com - robot_com) < PAYLOAD_TOLERANCE:
        return 0.0
    if not robot_com < target_com < top:
        raise ModelError(
            f"robot.com_height {target_com} m: a head payload can only raise the COM to between "
            f"{robot_com:.3f} m and {top:g} m"
        )
    return robot_mass * (target_com - robot_com) / (top - target_com)


def root_body(m: mujoco.MjModel) -> int:
    """The floating base: the body of the model's free joint."""
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise ModelError(f"expected one free joint (the floating base), found {len(free)}")
    return int(m.jnt_bodyid[free[0]])


def _check_robot_fields(scenario: Scenario, robot: RobotModel) -> None:
    """A full-body run is the model: refuse a scenario that gives it another mass or sole."""
    r = scenario.robot
    for name, given, own in (
        ("mass", r.mass, robot.mass),
        ("foot_length", r.foot_length, robot.foot_length),
        ("foot_width", r.foot_width, robot.foot_width),
    ):
        if abs(given - own) > MODEL_TOLERANCE:
            raise ModelError(
                f"robot.{name} = {given:g}: a full-body run uses the model's "
                f"({own:g}, {robot.path}); only the lipm backend takes another"
            )


def compile_robot(robot: RobotModel, dt: float) -> mujoco.MjModel:
    """The robot's MuJoCo model as walker simulates it, unmodified but for ``make_spec``'s
    additions, at the timestep ``dt`` [s] (for replays and renders)."""
    spec = make_spec(robot)
    spec.option.timestep = dt
    return spec.compile()


def reset_home(robot: RobotModel, m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """The model's home posture: its keyframe, or the one ``walker.robot_model`` computed."""
    key = robot.home_keyframe
    if key is not None:
        mujoco.mj_resetDataKeyframe(m, d, key)
    else:
        mujoco.mj_resetData(m, d)
        d.qpos[:] = robot.home_qpos


@dataclass(frozen=True)
class SimulatedModel:
    """What ``build_model`` makes.

    Attributes:
        model: the compiled model, payload and drive included.
        description: the robot the controller knows (without the payload).
        payload_mass: the head payload's mass [kg] (0: none).
    """

    model: mujoco.MjModel
    description: RobotDescription
    payload_mass: float


def build_model(scenario: Scenario, robot: RobotModel) -> SimulatedModel:
    """The robot's model at the scenario's physics step, with its payload and drive."""
    _check_robot_fields(scenario, robot)
    spec = make_spec(robot)
    spec.option.timestep = scenario.simulation.dt  # walker's, whatever the file says
    if robot.drive == "impedance":
        # the actuators' dynamics leave the home posture's COM as it is: made before the one
        # compile that a walk without a payload needs
        _ramped_servos(spec, robot)
    base_model = spec.compile()
    # the description is of the robot the controller knows: without a payload
    description = RobotDescription.from_model(robot)
    root = root_body(base_model)
    data = mujoco.MjData(base_model)
    reset_home(robot, base_model, data)
    mujoco.mj_forward(base_model, data)
    robot_com = data.subtree_com[root].copy()
    # The real robot may carry an unknown payload (robot.com_height differs from the model's):
    # the controller and the IK never hear of it.
    top = PAYLOAD_HEIGHT * robot.com_height
    payload_mass = _payload_mass(
        description.mass, float(robot_com[2]), scenario.robot.com_height, top
    )
    if payload_mass == 0:
        return SimulatedModel(base_model, description, payload_mass)
    _add_payload(spec, base_model.body(root).name, data.xpos[root], robot_com, top, payload_mass)
    return SimulatedModel(spec.compile(), description, payload_mass)


def _add_payload(spec, root_name: str, base_pos, robot_com, top: float, mass: float) -> None:
    """A box of ``mass`` [kg] on the root body, over the COM at the height ``top`` [m]."""
    body = spec.body(root_name).add_body(
        name="payload",
        pos=[robot_com[0] - base_pos[0], robot_com[1] - base_pos[1], top - base_pos[2]],
    )
    # the model computes no inertia from geoms: give the payload an explicit one (a
    # 0.16 x 0.16 x 0.1 m box)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0.0, 0.0, 0.0]
    half = np.array([0.08, 0.08, 0.05])
    body.inertia = mass / 3.0 * (half[[1, 0, 0]] ** 2 + half[[2, 2, 1]] ** 2)
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=half, rgba=[0.9, 0.6, 0.1, 1],
        contype=0, conaffinity=0, group=2,
    )  # fmt: skip


def _ramped_servos(spec, robot: RobotModel) -> None:
    """Each actuator a servo whose activation integrates ``ctrl``: the ramped target of an
    ``impedance`` drive (a motor becomes a servo of the commanded gains, as strong)."""
    for joint in robot.joints:
        actuator = spec.actuators[joint.actuator.index]
        actuator.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR  # the ramped target (module doc)
        actuator.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if joint.actuator.kind == "motor":
            actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            actuator.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            limit = joint.actuator.torque_limit
            if math.isfinite(limit):
                actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                actuator.forcerange = [-limit, limit]


@dataclass(frozen=True)
class ServoActuators:
    """What a ``servo`` drive's command needs: each actuator's kind, gains and limits, in the
    robot's joint order.

    Attributes:
        is_motor: a torque motor (else a position servo).
        kp: a servo's position gain [N m / rad] (1 for a motor).
        kv: its damping gain [N m s / rad].
        gear: the transmission ratio.
        lower: the control range's lower bound (-inf without one).
        upper: its upper bound (inf without one).
    """

    is_motor: NDArray[np.bool_]
    kp: NDArray[np.float64]
    kv: NDArray[np.float64]
    gear: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    @classmethod
    def of(cls, robot: RobotModel) -> ServoActuators:
        acts = [j.actuator for j in robot.joints]
        return cls(
            is_motor=np.array([a.kind == "motor" for a in acts]),
            kp=np.array([a.kp if a.kind == "position" else 1.0 for a in acts]),
            kv=np.array([a.kv for a in acts]),
            gear=np.array([a.gear for a in acts]),
            lower=np.array([a.ctrl_range[0] if a.ctrl_range else -np.inf for a in acts]),
            upper=np.array([a.ctrl_range[1] if a.ctrl_range else np.inf for a in acts]),
        )

"""What walker read from a robot's MJCF, and how closely MuJoCo and Pinocchio agree on it.

MuJoCo compiles the robot as walker simulates it (``walker.robot_model.make_spec``, asked
through ``walker.sim.probe``); Pinocchio
builds it from the robot file (``walker.kinematics.pinocchio_model``). Both read the same file, so
any disagreement (mass, COM, the sole and ankle frames, the COM velocity) is a parser or convention
bug, which this report is for. ``walker model`` prints it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from walker.kinematics.conventions import qpos_mujoco_to_pinocchio, qvel_mujoco_to_pinocchio
from walker.kinematics.pinocchio_model import build_pinocchio_model
from walker.robot_model import RobotModel, load_robot_model
from walker.sim.probe import MujocoProbe

__all__ = ["model_report", "format_model_report", "compared_frames"]


def compared_frames(robot: RobotModel) -> tuple[str, ...]:
    """The frames both libraries place: walker's sole and ankle frames."""
    return tuple(name for f in robot.feet for name in (f.sole_frame, f.ankle_frame))


def _compare_state(
    robot: RobotModel,
    probe: MujocoProbe,
    pn: tuple[pin.Model, pin.Data],
    qpos: np.ndarray,
    qvel: np.ndarray,
) -> dict[str, float]:
    pin_model, pin_data = pn
    probe.set_state(qpos, qvel)
    q = qpos_mujoco_to_pinocchio(qpos)
    v = qvel_mujoco_to_pinocchio(qvel, qpos)
    pin_com = pin.centerOfMass(pin_model, pin_data, q, v)
    pin.updateFramePlacements(pin_model, pin_data)
    pos_diff = rot_diff = 0.0
    for frame in compared_frames(robot):
        placement = pin_data.oMf[pin_model.getFrameId(frame)]
        position, rotation = probe.frame(frame)
        pos_diff = max(pos_diff, float(np.max(np.abs(placement.translation - position))))
        rot_diff = max(rot_diff, float(np.max(np.abs(placement.rotation - rotation))))
    return {
        "com_m": float(np.max(np.abs(pin_com - probe.com))),
        "com_velocity_mps": float(np.max(np.abs(pin_data.vcom[0] - probe.com_velocity))),
        "frame_position_m": pos_diff,
        "frame_rotation": rot_diff,
    }


def _foot_report(robot: RobotModel, side: str) -> dict[str, Any]:
    f = robot.foot(side)
    leg = f.leg
    return {
        "body": f.body,
        "leg_joints": list(f.leg_joints),
        "hip_joints": list(f.hip_joints),
        "knee_joints": list(f.knee_joints),
        "ankle_joints": list(f.ankle_joints),
        "sole_length_m": f.length,
        "sole_width_m": f.width,
        "sole_polygon_m": [list(p) for p in f.sole_polygon],
        "sole_geoms": list(f.sole_geoms),
        "sole_position_in_foot_m": list(f.sole_position),
        "ankle_position_in_foot_m": list(f.ankle_position),
        "leg": {
            "hip_lateral_m": leg.hip_lateral,
            "hip_height_m": leg.hip_height,
            "thigh_m": leg.thigh,
            "shank_m": leg.shank,
            "knee_offset_m": leg.knee_offset,
            "ankle_height_m": leg.ankle_height,
            "length_m": leg.length,
            "reach_m": leg.reach,
        },
    }


def model_report(
    robot: RobotModel | None = None, *, dt: float | None = None, n_random: int = 20, seed: int = 0
) -> dict[str, Any]:
    """What walker read from the robot's MJCF, and MuJoCo's and Pinocchio's agreement on it.

    Args:
        robot: the robot (default: the bundled biped).
        dt: the physics step walker runs it at [s] (default: the file's).
        n_random: random in-range configurations compared besides home.
        seed: seed of the ``np.random.Generator`` drawing them.

    Returns:
        A JSON-serialisable dict (see ``format_model_report`` for what it holds).

    Raises:
        ModelError: if either library cannot load the model.
    """
    robot = robot if robot is not None else load_robot_model()
    probe = MujocoProbe(robot, dt if dt is not None else robot.timestep)
    pin_model = build_pinocchio_model(robot)
    pin_data = pin_model.createData()
    home, worst, com_home = _agreement(robot, probe, (pin_model, pin_data), n_random, seed)
    return {
        "name": robot.name,
        "path": robot.path,
        "pinocchio_path": robot.pinocchio_path,
        "floor": "the file's own" if robot.has_floor else "walker's ground plane",
        "timestep_file_s": robot.timestep,
        "timestep_s": probe.timestep,
        "drive": robot.drive,
        "base_body": robot.base_body,
        "total_mass_kg": {
            "mujoco": probe.total_mass,
            "pinocchio": float(sum(inertia.mass for inertia in pin_model.inertias)),
        },
        "com_home_m": com_home,
        "com_height_m": robot.com_height,
        "home": {
            "source": robot.home_source,
            "base_height_m": robot.base_height,
            "joints": {j.name: j.home for j in robot.joints},
        },
        "feet": {side: _foot_report(robot, side) for side in ("left", "right")},
        "hip_spacing_m": robot.hip_spacing,
        "hip_yaw_limit_rad": robot.hip_yaw_limit,
        "posture_joints": list(robot.posture_joints),
        "bodies": probe.bodies(),
        "joints": [_joint_report(j) for j in robot.joints],
        "joint_order_matches": list(pin_model.names[2:]) == list(robot.joint_names),
        "agreement": {"n_random": n_random, "seed": seed, "home": home, "random_max": worst},
    }


def _agreement(
    robot: RobotModel, probe: MujocoProbe, pn: tuple[pin.Model, pin.Data], n_random: int, seed: int
) -> tuple[dict[str, float], dict[str, float], dict[str, list[float]]]:
    """MuJoCo's and Pinocchio's differences at home and their worst over ``n_random`` random
    states (drawn with ``seed``), and both libraries' COM at home."""
    home_qpos = np.array(robot.home_qpos)
    home = _compare_state(robot, probe, pn, home_qpos, np.zeros(probe.nv))
    com_mujoco = probe.com.tolist()
    com_pinocchio = pn[1].com[0].tolist()
    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(home, 0.0)
    for _ in range(n_random):
        qpos, qvel = probe.random_state(rng, home_qpos)
        for name, value in _compare_state(robot, probe, pn, qpos, qvel).items():
            worst[name] = max(worst[name], value)
    return home, worst, {"mujoco": com_mujoco, "pinocchio": com_pinocchio}


def _joint_report(j: Any) -> dict[str, Any]:
    """One joint's row of the report (``j`` a ``walker.robot_model.Joint``): its range, home
    angle, armature and actuator."""
    return {
        "name": j.name,
        "lower_rad": j.lower,
        "upper_rad": j.upper,
        "home_rad": j.home,
        "armature": j.armature,
        "actuator": j.actuator.name,
        "kind": j.actuator.kind,
        "kp_nm_per_rad": j.actuator.kp,
        "kv_nms_per_rad": j.actuator.kv,
        "torque_limit_nm": j.actuator.torque_limit,
        "ctrl_range": list(j.actuator.ctrl_range) if j.actuator.ctrl_range else None,
    }


def _xyz(v: list[float]) -> str:
    return "({:+.6f}, {:+.6f}, {:+.6f})".format(*v)


def _limit(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.0f}"


def format_model_report(report: dict[str, Any]) -> str:
    """A human-readable summary of ``model_report``'s dict."""
    mass = report["total_mass_kg"]
    agreement = report["agreement"]
    timestep = f"{report['timestep_file_s'] * 1e3:g} ms in the file, run at simulation.dt"
    lines = [
        f"robot: {report['name']} ({report['path']})",
        f"Pinocchio reads: {report['pinocchio_path']}",
        f"floor: {report['floor']}; timestep {timestep}; drive: {report['drive']}",
        f"base: {report['base_body']}; home posture: {report['home']['source']}, base "
        f"{report['home']['base_height_m']:.4f} m up",
        f"total mass [kg]: MuJoCo {mass['mujoco']:.6f}, Pinocchio {mass['pinocchio']:.6f}",
        f"COM at home [m]: MuJoCo {_xyz(report['com_home_m']['mujoco'])}, Pinocchio "
        f"{_xyz(report['com_home_m']['pinocchio'])}; {report['com_height_m']:.4f} above the soles",
    ]
    for side, foot in report["feet"].items():
        leg = foot["leg"]
        polygon = ", ".join(f"({x:+.4f}, {y:+.4f})" for x, y in foot["sole_polygon_m"])
        lines += [
            f"{side} foot: body {foot['body']}; hip {', '.join(foot['hip_joints'])}; knee "
            f"{', '.join(foot['knee_joints'])}; ankle {', '.join(foot['ankle_joints'])}",
            f"  sole {foot['sole_length_m']:.3f} x {foot['sole_width_m']:.3f} m from "
            f"{', '.join(foot['sole_geoms'])}; polygon [m, sole frame]: {polygon}",
            f"  leg: hip {leg['hip_lateral_m']:.3f} m out and {leg['hip_height_m']:.3f} m up, "
            f"thigh {leg['thigh_m']:.3f} + shank {leg['shank_m']:.3f} m, length "
            f"{leg['length_m']:.3f} m, reach {leg['reach_m']:.3f} m, ankle "
            f"{leg['ankle_height_m']:.3f} m above the sole",
        ]
    yaw = report["hip_yaw_limit_rad"]
    lines += [
        f"hip spacing {report['hip_spacing_m']:.3f} m; hip yaw range "
        + (f"+-{yaw:.2f} rad" if yaw is not None else "none (turning not checked)"),
        "posture joints (held at home): " + (", ".join(report["posture_joints"]) or "none"),
        "",
        f"{'joint':<22}{'range [rad]':>16}{'home':>8}  {'actuator':<9}{'kp':>9}{'kv':>9}"
        f"{'limit [Nm]':>11}",
    ]
    for j in report["joints"]:
        lines.append(
            f"{j['name']:<22}{j['lower_rad']:>+8.2f}{j['upper_rad']:>+8.2f}{j['home_rad']:>+8.3f}"
            f"  {j['kind']:<9}{j['kp_nm_per_rad']:>9.1f}{j['kv_nms_per_rad']:>9.2f}"
            f"{_limit(j['torque_limit_nm']):>11}"
        )
    lines += ["", f"{'body':<26}{'mass [kg]':>10}"]
    lines += [f"{b['name']:<26}{b['mass_kg']:>10.3f}" for b in report["bodies"]]
    lines += [
        "",
        f"joint order MuJoCo == Pinocchio: {report['joint_order_matches']}",
        f"MuJoCo vs Pinocchio, max abs difference (home; {agreement['n_random']} random "
        f"configurations, seed {agreement['seed']}):",
    ]
    for name in agreement["home"]:
        lines.append(
            f"  {name:<18}{agreement['home'][name]:.1e}   {agreement['random_max'][name]:.1e}"
        )
    return "\n".join(lines)

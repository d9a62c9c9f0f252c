"""Cross-check the biped model as MuJoCo and Pinocchio see it: mass, COM, frames, joints.

MuJoCo loads the scene (``scene.xml``, which includes the robot); Pinocchio loads the robot file the
scene includes (its MJCF parser does not follow ``<include>``). Both read the same robot MJCF, so
any disagreement is a parser or convention bug, which is what this report is for.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from walker.errors import ModelError
from walker.kinematics.conventions import qpos_mujoco_to_pinocchio, qvel_mujoco_to_pinocchio
from walker.kinematics.ik import JOINT_NAMES
from walker.paths import MODEL_DIR

__all__ = [
    "DEFAULT_SCENE_PATH",
    "COMPARED_SITES",
    "model_report",
    "format_model_report",
    "robot_path_of_scene",
]

DEFAULT_SCENE_PATH = MODEL_DIR / "biped" / "scene.xml"
COMPARED_SITES = ("left_sole", "right_sole", "left_ankle", "right_ankle", "imu")
_FOOT_GEOMS = ("left_foot_collision", "right_foot_collision")
_BASE_POSITION_SPREAD_M = 0.5
_BASE_VELOCITY_SPREAD = 1.0  # [m/s] and [rad/s]
_JOINT_VELOCITY_SPREAD_RADPS = 3.0


def robot_path_of_scene(scene_path: str | Path) -> Path:
    """The robot MJCF a scene includes (the scene itself if it includes nothing).

    Raises:
        ModelError: if the scene cannot be parsed or includes more than one file.
    """
    path = Path(scene_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read MJCF: {exc}") from exc
    includes = [inc.get("file") for inc in root.iter("include") if inc.get("file")]
    if not includes:
        return path
    if len(includes) > 1:
        raise ModelError(f"{path}: includes {includes}; expected exactly one robot file")
    return path.parent / includes[0]


def _random_state(
    model: mujoco.MjModel, rng: np.random.Generator, home_qpos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A random in-range MuJoCo (qpos, qvel): base pose around home, hinges uniform in range."""
    qpos = home_qpos.copy()
    qpos[:3] += rng.uniform(-_BASE_POSITION_SPREAD_M, _BASE_POSITION_SPREAD_M, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    lower, upper = model.jnt_range[1:].T
    qpos[7:] = rng.uniform(lower, upper)
    qvel = np.concatenate(
        [
            rng.uniform(-_BASE_VELOCITY_SPREAD, _BASE_VELOCITY_SPREAD, 6),
            rng.uniform(-_JOINT_VELOCITY_SPREAD_RADPS, _JOINT_VELOCITY_SPREAD_RADPS, model.nv - 6),
        ]
    )
    return qpos, qvel


def _compare_state(
    mj_model: mujoco.MjModel,
    mj_data: mujoco.MjData,
    pin_model: pin.Model,
    pin_data: pin.Data,
    qpos: np.ndarray,
    qvel: np.ndarray,
) -> dict[str, float]:
    mj_data.qpos[:] = qpos
    mj_data.qvel[:] = qvel
    mujoco.mj_forward(mj_model, mj_data)
    mujoco.mj_subtreeVel(mj_model, mj_data)
    q = qpos_mujoco_to_pinocchio(qpos)
    v = qvel_mujoco_to_pinocchio(qvel, qpos)
    pin_com = pin.centerOfMass(pin_model, pin_data, q, v)
    pin.updateFramePlacements(pin_model, pin_data)
    com_diff = float(np.max(np.abs(pin_com - mj_data.subtree_com[1])))
    vcom_diff = float(np.max(np.abs(pin_data.vcom[0] - mj_data.subtree_linvel[1])))
    pos_diff = 0.0
    rot_diff = 0.0
    for site in COMPARED_SITES:
        placement = pin_data.oMf[pin_model.getFrameId(site)]
        pos_diff = max(
            pos_diff, float(np.max(np.abs(placement.translation - mj_data.site(site).xpos)))
        )
        mj_rotation = mj_data.site(site).xmat.reshape(3, 3)
        rot_diff = max(rot_diff, float(np.max(np.abs(placement.rotation - mj_rotation))))
    return {
        "com_m": com_diff,
        "com_velocity_mps": vcom_diff,
        "site_position_m": pos_diff,
        "site_rotation": rot_diff,
    }


def load_models(scene_path: Path, robot_path: Path | None = None):
    """MuJoCo's model of the scene and Pinocchio's of the robot file it includes.

    Returns:
        (mujoco.MjModel, pinocchio.Model, robot_path).

    Raises:
        ModelError: naming the file either library cannot load.
    """
    scene = Path(scene_path)
    robot = Path(robot_path) if robot_path is not None else robot_path_of_scene(scene)
    try:
        mj_model = mujoco.MjModel.from_xml_path(str(scene))
    except Exception as exc:  # mujoco raises ValueError with the compiler message
        raise ModelError(f"{scene}: MuJoCo cannot load it: {exc}") from None
    try:
        pin_model = pin.buildModelFromMJCF(str(robot))
    except Exception as exc:
        raise ModelError(f"{robot}: Pinocchio cannot load it: {exc}") from None
    return mj_model, pin_model, robot


def model_report(
    scene_path: str | Path | None = None, *, n_random: int = 20, seed: int = 0
) -> dict[str, Any]:
    """Key numbers of the biped and how closely MuJoCo and Pinocchio agree on them.

    Args:
        scene_path: the MuJoCo scene; defaults to the bundled ``models/biped/scene.xml``.
        n_random: random in-range configurations compared besides ``home``.
        seed: seed of the ``np.random.Generator`` drawing them.

    Returns:
        A JSON-serialisable dict: ``scene_path``, ``robot_path``, ``total_mass_kg``
        (``mujoco``/``pinocchio``), ``com_home_m`` (both), ``bodies`` (name, mass),
        ``foot`` (length/width/thickness, sole separation at home), ``joints`` (name, range),
        ``actuators`` (name, kp, kv, force limit), ``joint_order_matches`` and ``agreement``
        (max abs differences at home and over the random configurations).

    Raises:
        ModelError: if either library cannot load the model.
    """
    scene = Path(scene_path) if scene_path is not None else DEFAULT_SCENE_PATH
    mj_model, pin_model, robot = load_models(scene)
    mj_data = mujoco.MjData(mj_model)
    pin_data = pin_model.createData()

    key = mj_model.key("home").id
    home_qpos = mj_model.key_qpos[key].copy()
    home_qvel = np.zeros(mj_model.nv)

    mj_joint_names = [mj_model.joint(i).name for i in range(1, mj_model.njnt)]
    pin_joint_names = list(pin_model.names[2:])

    home = _compare_state(mj_model, mj_data, pin_model, pin_data, home_qpos, home_qvel)
    com_home_mujoco = mj_data.subtree_com[1].copy()
    com_home_pinocchio = pin_data.com[0].copy()
    sole_left = mj_data.site("left_sole").xpos.copy()
    sole_right = mj_data.site("right_sole").xpos.copy()

    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(home, 0.0)
    for _ in range(n_random):
        qpos, qvel = _random_state(mj_model, rng, home_qpos)
        for name, value in _compare_state(
            mj_model, mj_data, pin_model, pin_data, qpos, qvel
        ).items():
            worst[name] = max(worst[name], value)

    foot_size = mj_model.geom(_FOOT_GEOMS[0]).size
    actuators = []
    for i in range(mj_model.nu):
        actuators.append(
            {
                "name": mj_model.actuator(i).name,
                "joint": mj_model.joint(mj_model.actuator_trnid[i, 0]).name,
                "kp_nm_per_rad": float(mj_model.actuator_gainprm[i, 0]),
                "kv_nms_per_rad": float(-mj_model.actuator_biasprm[i, 2]),
                "force_limit_nm": float(mj_model.actuator_forcerange[i, 1]),
            }
        )
    return {
        "scene_path": str(scene),
        "robot_path": str(robot),
        "timestep_s": float(mj_model.opt.timestep),
        "total_mass_kg": {
            "mujoco": float(mj_model.body_subtreemass[0]),
            "pinocchio": float(sum(inertia.mass for inertia in pin_model.inertias)),
        },
        "com_home_m": {
            "mujoco": com_home_mujoco.tolist(),
            "pinocchio": com_home_pinocchio.tolist(),
        },
        "bodies": [
            {"name": mj_model.body(i).name, "mass_kg": float(mj_model.body_mass[i])}
            for i in range(1, mj_model.nbody)
        ],
        "foot": {
            "length_m": float(2 * foot_size[0]),
            "width_m": float(2 * foot_size[1]),
            "thickness_m": float(2 * foot_size[2]),
            "sole_separation_home_m": float(np.linalg.norm(sole_left - sole_right)),
            "sole_height_home_m": float(max(sole_left[2], sole_right[2])),
        },
        "joints": [
            {
                "name": mj_model.joint(i).name,
                "lower_rad": float(mj_model.jnt_range[i, 0]),
                "upper_rad": float(mj_model.jnt_range[i, 1]),
            }
            for i in range(1, mj_model.njnt)
        ],
        "actuators": actuators,
        "joint_order_matches": mj_joint_names == pin_joint_names == list(JOINT_NAMES),
        "agreement": {
            "n_random": n_random,
            "seed": seed,
            "home": home,
            "random_max": worst,
        },
    }


def _xyz(v: list[float]) -> str:
    return "({:+.6f}, {:+.6f}, {:+.6f})".format(*v)


def format_model_report(report: dict[str, Any]) -> str:
    """A human-readable summary of ``model_report``'s dict."""
    mass = report["total_mass_kg"]
    com_mj = report["com_home_m"]["mujoco"]
    com_pin = report["com_home_m"]["pinocchio"]
    foot = report["foot"]
    agreement = report["agreement"]
    lines = [
        f"scene: {report['scene_path']}",
        f"robot: {report['robot_path']} (Pinocchio)",
        f"timestep: {report['timestep_s'] * 1e3:g} ms",
        f"total mass [kg]: MuJoCo {mass['mujoco']:.6f}, Pinocchio {mass['pinocchio']:.6f}",
        f"COM at home [m]: MuJoCo {_xyz(com_mj)}, Pinocchio {_xyz(com_pin)}",
        f"foot [m]: {foot['length_m']:.3f} long, {foot['width_m']:.3f} wide, "
        f"{foot['thickness_m']:.3f} thick; soles {foot['sole_separation_home_m']:.3f} apart "
        f"at home, {foot['sole_height_home_m']:.1e} above the floor",
        "",
        f"{'body':<22}{'mass [kg]':>10}",
    ]
    lines += [f"{b['name']:<22}{b['mass_kg']:>10.3f}" for b in report["bodies"]]
    lines += [
        "",
        f"{'joint':<20}{'range [rad]':>18}{'kp [Nm/rad]':>13}{'kv [Nms/rad]':>14}"
        f"{'limit [Nm]':>12}",
    ]
    actuators = {a["joint"]: a for a in report["actuators"]}
    for joint in report["joints"]:
        act = actuators.get(joint["name"])
        gains = (
            f"{act['kp_nm_per_rad']:>13.0f}{act['kv_nms_per_rad']:>14.1f}"
            f"{act['force_limit_nm']:>12.0f}"
            if act
            else ""
        )
        lines.append(
            f"{joint['name']:<20}{joint['lower_rad']:>+9.2f}{joint['upper_rad']:>+9.2f}{gains}"
        )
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

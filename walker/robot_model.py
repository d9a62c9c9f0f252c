"""The robot as data: one ``RobotModel``, read once from an MJCF file, answers every question about
the robot (its base, feet, legs, soles, masses, limits and actuators).

A robot is given as an MJCF file: a robot file, or a scene that includes one (or holds it). MuJoCo
compiles it, so every MJCF feature MuJoCo accepts (default classes, includes, rotated frames,
meshes) is read as MuJoCo reads it. From the compiled model and its home posture walker reads:

- the floating base: the body of the one free joint;
- the two feet: the lowest bodies with collision geometry at the ends of the two leg chains that
  leave the base (or the bodies named by ``robot.left_foot`` / ``robot.right_foot``); left is the
  one on the base's +y side;
- each leg's joints: the hinges on the path from the base to its foot that the other leg does not
  share, base first (at least six: three at the hip, then the knee, and the last two are the
  ankle); every other hinge (waist, arms, head) is held by a posture task;
- the home posture: the keyframe named ``home``, else the first keyframe, else one computed with
  the knees bent (``HOME_KNEE_BEND``; a keyframe whose knees bend less is bent to it);
- each sole: the floor-touching points of the foot's collision geoms (any shape) at home, their
  convex hull in the sole frame (the foot frame turned to the base's axes at home, its origin at
  the hull's bounding-box centre on the sole plane);
- the ankle point (nearest the ankle joints' axes), the hip point (nearest the hip joints' axes),
  the leg's length and reach, the hip spacing, mass, COM height, joint limits and actuators.

Lengths read from geometry are rounded to ``GEOMETRY_DIGITS`` decimals of a metre, and the mass and
COM height that set defaults (``mass``, ``com_height``) to ``MASS_DIGITS`` / ``HEIGHT_DIGITS``: a
model's own float noise (1e-17 m from a rotation) does not become a property of the robot.

The module's data types import nothing heavy; ``load_robot_model`` imports MuJoCo when it runs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from walker.errors import ModelError
from walker.paths import MODEL_DIR

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "Actuator",
    "Foot",
    "Joint",
    "LegGeometry",
    "RobotModel",
    "DEFAULT_ROBOT",
    "MIN_KNEE_BEND",
    "ANKLE_REACH",
    "SIDES",
    "bundled_robots",
    "load_robot_model",
    "make_spec",
    "resolve_robot_path",
]

DEFAULT_ROBOT = "biped"
SIDES = ("left", "right")
SIDE_SIGN = {"left": 1, "right": -1}
# [rad] knee flexion every double-support stance must leave: a straight knee makes the leg IK
# singular (the bundled biped stands at home with 0.6 rad)
MIN_KNEE_BEND = 0.25
GEOMETRY_DIGITS = 12  # lengths read from geometry, rounded to the picometre [m]
MASS_DIGITS = 3  # [kg]
HEIGHT_DIGITS = 4  # the COM height that sets the LIPM's, to 0.1 mm [m]
SOLE_CONTACT_TOLERANCE = 0.002  # [m] a collision point this close to a foot's lowest touches
FOOT_LOW_TOLERANCE = 0.02  # [m] a body whose geoms reach this close to the lowest is a foot
SNAP_TOLERANCE = 1e-6  # a rotation this close to an axis permutation is taken as it
HOME_KNEE_BEND = 0.6  # [rad] of a computed home posture
DRIVE_TEXT = "walker.drive"  # <custom><text name="walker.drive" data="impedance"/></custom>
DRIVES = ("servo", "impedance")
_SAMPLES = 16  # points per circle when a round geom's footprint is sampled


@dataclass(frozen=True)
class Actuator:
    """The actuator that drives one joint, as the model states it.

    Attributes:
        name: the actuator's name (or ``actuator <id>``).
        kind: ``"position"`` (a servo: force ``kp (ctrl - q) - kv qdot``) or ``"motor"`` (force
            ``ctrl``), both times ``gear``.
        kp: position gain [N m / rad] (0 for a motor), gear included.
        kv: velocity gain [N m s / rad] (0 for a motor), gear included.
        gear: the transmission's gear.
        ctrl_range: (lo, hi) of ``ctrl`` [rad for a servo, N m / gear for a motor], or None.
        torque_limit: the largest joint torque it can apply [N m] (its force range times the gear,
            and the joint's ``actuatorfrcrange``); inf if unlimited.
        index: its index in the compiled model.
    """

    name: str
    kind: str
    kp: float
    kv: float
    gear: float
    ctrl_range: tuple[float, float] | None
    torque_limit: float
    index: int


@dataclass(frozen=True)
class Joint:
    """One actuated hinge.

    Attributes:
        name: the joint's name.
        lower, upper: its range [rad] (-inf, inf when unlimited).
        armature: reflected rotor inertia [kg m^2].
        damping: passive joint damping [N m s / rad].
        inertia: what the joint moves at home, base held: its diagonal entry of the mass matrix
            (the bodies below it about its axis, and the armature) [kg m^2].
        home: its angle at home [rad].
        actuator: what drives it.
        qpos_index, dof_index: its address in MuJoCo's qpos and qvel.
    """

    name: str
    lower: float
    upper: float
    armature: float
    damping: float
    inertia: float
    home: float
    actuator: Actuator
    qpos_index: int
    dof_index: int


@dataclass(frozen=True)
class LegGeometry:
    """One leg's dimensions as the gait checks need them.

    Attributes:
        hip_lateral: the hip point's lateral offset from the base's centre line, outward [m].
        hip_height: the hip point above the floor at home [m].
        thigh: the hip point's distance from the knee axis [m].
        shank: the ankle point's distance from the knee axis [m].
        ankle_height: the ankle point above the sole plane [m].
        knee_offset: the hip and ankle points' distance apart along the knee axis [m].
        hip_forward: the hip point ahead of the COM at home, in the base's frame [m] (the IK
            holds the COM on the plan, so that is where the hips are) [m].
        ankle_forward: the ankle point ahead of the sole centre, in the sole's frame [m].
        ankle_outward: the ankle point outward of the sole centre (to the leg's own side) [m].
    """

    hip_lateral: float
    hip_height: float
    thigh: float
    shank: float
    ankle_height: float
    knee_offset: float = 0.0
    hip_forward: float = 0.0
    ankle_forward: float = 0.0
    ankle_outward: float = 0.0

    @property
    def length(self) -> float:
        """Hip-to-ankle distance with the knee straight [m]."""
        a, b, s = self.thigh, self.shank, self.knee_offset
        return math.sqrt(s * s + (a + b) ** 2)

    @property
    def reach(self) -> float:
        """Longest hip-to-ankle distance the leg is allowed [m]: knee bent MIN_KNEE_BEND.

        Law of cosines about the knee axis; with thigh = shank and no offset it is
        (thigh + shank) * cos(MIN_KNEE_BEND / 2).
        """
        a, b, s = self.thigh, self.shank, self.knee_offset
        return math.sqrt(s * s + a * a + b * b + 2.0 * a * b * math.cos(MIN_KNEE_BEND))

    def extension(self, separation_forward: float, separation_lateral: float) -> float:
        """Hip-to-ankle distance [m] with both soles flat on the floor, this one the front or the
        rear sole (the longer of the two).

        Args:
            separation_forward: fore-aft distance between the two sole centres [m].
            separation_lateral: lateral distance between the two sole centres [m].

        The COM is at home height midway between the soles (the IK holds the model's home COM
        height, and the COM crosses the feet midpoint when the support changes), so each sole
        is half the separation from it, the hip ``hip_forward`` ahead of it and ``hip_lateral``
        out, the ankle ``ankle_forward`` and ``ankle_outward`` from its sole's centre.
        """
        dy = 0.5 * separation_lateral + self.ankle_outward - self.hip_lateral
        offset = self.ankle_forward - self.hip_forward
        half = 0.5 * separation_forward
        return max(self.hip_to_ankle(half + offset, dy), self.hip_to_ankle(-half + offset, dy))

    def hip_point(self, com: Any, heading: Any, side: int) -> Any:
        """The hip point's floor position [m] with the COM at ``com`` (x, y) and the base at
        ``heading`` [rad] (floats, or arrays row by row); ``side`` +1 left, -1 right.

        The robot is taken rigid above the knees: the hips are where they are about the COM at
        home. Measured against the whole-body IK along walking plans, the hip-to-ankle distance
        this gives is within 7 mm (biped) and 5 mm (humanoid) of the IK's at the leg's longest,
        short of it: the legs' own mass moves with the feet and the hips with it. The knee's
        margin (``MIN_KNEE_BEND``) covers that.
        """
        c, s = np.cos(heading), np.sin(heading)
        along, across = self.hip_forward, side * self.hip_lateral
        x = com[..., 0] + c * along - s * across
        y = com[..., 1] + s * along + c * across
        return np.stack([x, y], axis=-1)

    def ankle_point(self, sole: Any, yaw: Any, side: int) -> Any:
        """The ankle point's floor position [m] of a flat sole centred at ``sole`` (x, y),
        heading ``yaw`` [rad] (floats, or arrays row by row); ``side`` +1 left, -1 right."""
        c, s = np.cos(yaw), np.sin(yaw)
        along, across = self.ankle_forward, side * self.ankle_outward
        return np.stack(
            [sole[..., 0] + c * along - s * across, sole[..., 1] + s * along + c * across], axis=-1
        )

    def hip_to_ankle(self, dx: Any, dy: Any, sole_height: Any = 0.0) -> Any:
        """Hip-to-ankle distance [m] of a flat sole ``dx``, ``dy`` [m] from the hip and
        ``sole_height`` [m] above the floor: floats, or numpy arrays entry by entry."""
        dz = self.hip_height - self.ankle_height - sole_height
        total = dx * dx + dy * dy + dz * dz
        if isinstance(total, float):
            return math.sqrt(total)
        return np.sqrt(total)


@dataclass(frozen=True)
class Foot:
    """One foot and its leg.

    Attributes:
        side: "left" or "right".
        sign: +1 left, -1 right (the footstep planner's LEFT / RIGHT).
        body: the foot body's name.
        leg_joints: the leg's hinges, base first (names).
        hip_joints: the first three of them.
        knee_joints: those between the hip and the ankle.
        ankle_joints: the last two, nearest the foot last.
        sole_position: the sole frame's origin in the foot body's frame [m], (3,).
        sole_rotation: the sole frame's axes in the foot body's frame (sole to body), (3, 3).
        ankle_position: the ankle point in the foot body's frame [m], (3,).
        sole_polygon: the sole's convex hull in the sole frame, counter-clockwise [m], (k, 2).
        half_length, half_width: half the hull's extent along the sole's x and y [m]; the sole
            frame's origin is the extent's centre.
        sole_geoms: the collision geoms that form the sole.
        collision_geoms: every collision geom of the foot (the sole's and any other).
        leg: the leg's dimensions.
    """

    side: str
    sign: int
    body: str
    leg_joints: tuple[str, ...]
    hip_joints: tuple[str, ...]
    knee_joints: tuple[str, ...]
    ankle_joints: tuple[str, ...]
    sole_position: tuple[float, float, float]
    sole_rotation: tuple[tuple[float, float, float], ...]
    ankle_position: tuple[float, float, float]
    sole_polygon: tuple[tuple[float, float], ...]
    half_length: float
    half_width: float
    sole_geoms: tuple[str, ...]
    collision_geoms: tuple[str, ...]
    leg: LegGeometry

    @property
    def sole_frame(self) -> str:
        """The name walker gives the sole frame (a Pinocchio frame, a MuJoCo site)."""
        return f"walker_{self.side}_sole"

    @property
    def ankle_frame(self) -> str:
        """The name walker gives the ankle point's frame."""
        return f"walker_{self.side}_ankle"

    @property
    def length(self) -> float:
        return 2.0 * self.half_length

    @property
    def width(self) -> float:
        return 2.0 * self.half_width


@dataclass(frozen=True)
class RobotModel:
    """Everything walker knows of a robot, read from its MJCF (``load_robot_model``).

    Attributes:
        name: the model's name.
        path: the file given (robot or scene) [absolute].
        pinocchio_path: the robot file Pinocchio builds from (the scene's include, or ``path``).
        has_floor: the file has its own floor (else walker adds its ground plane).
        timestep: the file's own timestep [s] (walker's ``simulation.dt`` replaces it).
        base_body: the floating base.
        joints: every actuated hinge, in the model's order.
        feet: (left, right).
        posture_joints: the hinges outside the legs (waist, arms, head), held at home.
        home_qpos: the home posture, MuJoCo order ``[x y z qw qx qy qz, hinges]``.
        home_source: where it came from: ``keyframe 'home'``, another keyframe, or computed.
        home_keyframe: the keyframe's index, or None when computed.
        mass: total mass [kg], to ``MASS_DIGITS``.
        com_height: the COM above the soles at home [m], to ``HEIGHT_DIGITS``.
        com_height_exact: the same, unrounded (what the IK holds).
        hip_spacing: lateral distance between the two hip points [m].
        hip_yaw_limit: how far each hip can turn its leg about the vertical: the smaller bound of
            the most vertical hip joint of each leg [rad] (None: no limited yaw joint).
        hip_yaw_joints: those joints (left, right), or () without them.
        drive: ``"servo"`` (the actuators as they are: a servo's reference, a motor's torque) or
            ``"impedance"`` (drives that take joint impedance commands, gains per tick).
        body_names: every body of the robot (push points).
        ground_offset: the soles' height above z = 0 at home [m] (0 when the keyframe stands on
            the floor).
    """

    name: str
    path: str
    pinocchio_path: str
    has_floor: bool
    timestep: float
    base_body: str
    joints: tuple[Joint, ...]
    feet: tuple[Foot, Foot]
    posture_joints: tuple[str, ...]
    home_qpos: tuple[float, ...]
    home_source: str
    home_keyframe: int | None
    mass: float
    mass_exact: float
    com_height: float
    com_height_exact: float
    hip_spacing: float
    hip_yaw_limit: float | None
    hip_yaw_joints: tuple[str, ...]
    drive: str
    body_names: tuple[str, ...]
    ground_offset: float

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def left(self) -> Foot:
        return self.feet[0]

    @property
    def right(self) -> Foot:
        return self.feet[1]

    def foot(self, side: str) -> Foot:
        return self.feet[SIDES.index(side)]

    @property
    def foot_length(self) -> float:
        """The sole's length [m] (the shorter foot's, along the sole's x)."""
        return round(min(f.length for f in self.feet), GEOMETRY_DIGITS)

    @property
    def foot_width(self) -> float:
        """The sole's width [m] (the narrower foot's)."""
        return round(min(f.width for f in self.feet), GEOMETRY_DIGITS)

    @property
    def leg_length(self) -> float:
        """Hip-to-ankle distance with the knee straight, the shorter leg's [m]."""
        return min(f.leg.length for f in self.feet)

    @property
    def leg_reach(self) -> float:
        """The shorter leg's reach (knee bent ``MIN_KNEE_BEND``) [m]."""
        return min(f.leg.reach for f in self.feet)

    @property
    def base_height(self) -> float:
        """The base above the floor at home [m]."""
        return float(self.home_qpos[2]) - self.ground_offset

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    def indices(self, names: tuple[str, ...]) -> tuple[int, ...]:
        order = {n: i for i, n in enumerate(self.joint_names)}
        return tuple(order[n] for n in names)

    @property
    def actuator_kinds(self) -> tuple[str, ...]:
        return tuple(sorted({j.actuator.kind for j in self.joints}))

    @property
    def servo_frequency(self) -> float:
        """The fastest mode of the robot's own position servos, ``max sqrt(kp / inertia)`` over
        its joints (each joint's inertia at home, base held, armature included) [rad/s]; 0 for
        a drive that takes impedance commands (its servos are walker's, ramped inside the
        physics step).

        A ``servo`` drive holds each control tick's reference over the tick, computed from the
        state at its start: that sample-and-hold command only approximates the continuous one
        while the tick is short against this mode."""
        if self.drive != "servo":
            return 0.0
        modes = [
            math.sqrt(j.actuator.kp / j.inertia)
            for j in self.joints
            if j.actuator.kind == "position" and j.actuator.kp > 0 and j.inertia > 0
        ]
        return max(modes, default=0.0)

    def describe(self) -> str:
        """One line: the file, mass, COM height and the feet."""
        return (
            f"{self.name} ({self.path}): {self.mass:g} kg, COM {self.com_height:g} m, "
            f"{len(self.joints)} joints, feet {self.left.body} / {self.right.body}"
        )


# -- locating the file ---------------------------------------------------------------------------
def bundled_robots() -> dict[str, Path]:
    """The bundled robots' names and their scene files (``models/<name>/scene.xml``)."""
    return {p.parent.name: p for p in sorted(MODEL_DIR.glob("*/scene.xml"))}


def resolve_robot_path(name_or_path: str | Path, base_dir: Path | None = None) -> Path:
    """A bundled robot's scene, or a file path (relative ones from ``base_dir``), absolute.

    Raises:
        ModelError: neither a bundled robot nor an existing file.
    """
    text = str(name_or_path)
    bundled = bundled_robots()
    if text in bundled:
        return bundled[text].resolve()
    path = Path(text).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    path = path.resolve()
    if path.is_dir():
        raise ModelError(f"{path}: is a directory; give the robot's MJCF file (or a scene.xml)")
    if not path.is_file():
        names = ", ".join(bundled)
        raise ModelError(f"{path}: no such file (and not a bundled robot: {names})")
    return path


def _included_robot_file(path: Path) -> Path:
    """The file of the scene ``path`` that holds the free joint: an included file, or itself.

    Pinocchio's MJCF parser does not follow ``<include>``, so it reads the robot from there.
    """
    import xml.etree.ElementTree as ET

    def holds_free_joint(root: ET.Element) -> bool:
        return root.find(".//freejoint") is not None or any(
            j.get("type") == "free" for j in root.iter("joint")
        )

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read it as XML: {exc}") from None
    if holds_free_joint(root):
        return path
    for include in root.iter("include"):
        name = include.get("file")
        if not name:
            continue
        child = (path.parent / name).resolve()
        try:
            if holds_free_joint(ET.parse(child).getroot()):
                return child
        except (OSError, ET.ParseError):
            continue  # MuJoCo's compile reports a broken include
    return path


# -- the MuJoCo spec walker simulates -------------------------------------------------------------
def _read_spec(path: Path) -> mujoco.MjSpec:
    import mujoco

    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise ModelError(f"{path}: MuJoCo cannot read this MJCF: {_one_line(exc)}") from None


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"{path}: MuJoCo cannot compile this MJCF: {_one_line(exc)}") from None


def _world_geoms(spec: mujoco.MjSpec) -> list:
    return list(spec.worldbody.geoms)


def _add_ground(spec: mujoco.MjSpec) -> None:
    """walker's ground plane (and a light and sky for video) for a robot file without a floor."""
    import mujoco

    spec.worldbody.add_geom(
        name="walker_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
        contype=1, conaffinity=1, rgba=[0.2, 0.3, 0.4, 1.0],
    )  # fmt: skip
    spec.worldbody.add_light(
        name="walker_light", pos=[0.0, 0.0, 3.5], dir=[0.0, 0.0, -1.0],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )  # fmt: skip


UNNAMED_GEOM = "walker_geom_{}"  # the name walker gives a geom its file leaves unnamed


def _prepared_spec(path: Path) -> mujoco.MjSpec:
    """The file's spec with every unnamed geom named (``UNNAMED_GEOM``, by its place in the
    file, so walker can name a sole geom wherever it refers to it) and walker's ground plane
    where the file has no floor (no geom on the world body)."""
    spec = _read_spec(path)
    for i, geom in enumerate(spec.geoms):
        if not geom.name:
            geom.name = UNNAMED_GEOM.format(i)
    if not _world_geoms(spec):
        _add_ground(spec)
    return spec


def make_spec(robot: RobotModel) -> mujoco.MjSpec:
    """The MjSpec walker simulates for ``robot``: its file as it is, with walker's ground plane
    (and floor contact pairs for soles that collide only through explicit pairs) where it has no
    floor, and a site at each sole and ankle frame. Nothing else is changed: actuators, gains,
    contacts and options are the file's (the caller sets the timestep)."""
    import mujoco

    path = Path(robot.path)
    spec = _prepared_spec(path)
    if not robot.has_floor:
        for foot in robot.feet:
            for name in foot.sole_geoms:
                geom = spec.geom(name)
                if not (geom.contype & 1 or geom.conaffinity & 1):
                    spec.add_pair(geomname1="walker_floor", geomname2=name)
    for foot in robot.feet:
        body = spec.body(foot.body)
        rot = np.array(foot.sole_rotation)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        body.add_site(
            name=foot.sole_frame, pos=list(foot.sole_position), quat=quat.tolist(),
            group=5, size=[0.01, 0.01, 0.01],
        )  # fmt: skip
        body.add_site(
            name=foot.ankle_frame, pos=list(foot.ankle_position), quat=quat.tolist(),
            group=5, size=[0.01, 0.01, 0.01],
        )  # fmt: skip
    return spec


# -- reading the compiled model ------------------------------------------------------------------
def _name(m: mujoco.MjModel, kind: Any, i: int, what: str) -> str:
    import mujoco

    return mujoco.mj_id2name(m, kind, i) or f"{what} {i}"


def _drive(m: mujoco.MjModel, path: Path, actuators: list[Actuator]) -> str:
    """The file's ``walker.drive`` text; else ``servo`` for position servos, ``impedance`` for
    torque motors (walker's own joint impedance, ``walker.interfaces.joint_stiffness``)."""
    import mujoco

    kinds = {a.kind for a in actuators}
    if len(kinds) > 1:
        motors = [a.name for a in actuators if a.kind == "motor"]
        raise ModelError(
            f"{path}: the joints mix position servos and torque motors (motors: "
            f"{', '.join(motors)}); walker drives a robot whose joints are all one or the other"
        )
    for i in range(m.ntext):
        if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TEXT, i) == DRIVE_TEXT:
            start = int(m.text_adr[i])
            raw = bytes(m.text_data[start : start + int(m.text_size[i])]).split(b"\0")[0]
            value = raw.decode().strip()
            if value not in DRIVES:
                raise ModelError(
                    f"{path}: <custom><text name='{DRIVE_TEXT}'> must be one of "
                    f"{', '.join(DRIVES)}, got {value!r}"
                )
            return value
    return "impedance" if kinds == {"motor"} else "servo"


def _actuators(m: mujoco.MjModel, path: Path, hinges: list[int]) -> dict[int, Actuator]:
    """Each hinge's one actuator; refuses actuators walker cannot drive and undriven hinges."""
    import mujoco

    by_joint: dict[int, Actuator] = {}
    for a in range(m.nu):
        name = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a, "actuator")
        if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            raise ModelError(
                f"{path}: actuator '{name}' does not drive a joint (transmission "
                f"{mujoco.mjtTrn(m.actuator_trntype[a]).name}); walker drives joint actuators only"
            )
        joint = int(m.actuator_trnid[a, 0])
        jname = _name(m, mujoco.mjtObj.mjOBJ_JOINT, joint, "joint")
        if joint in by_joint:
            raise ModelError(
                f"{path}: joint '{jname}' has two actuators ('{by_joint[joint].name}' and "
                f"'{name}'); walker needs one per joint"
            )
        gear = float(m.actuator_gear[a, 0])
        gain, bias = m.actuator_gainprm[a], m.actuator_biasprm[a]
        fixed = m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        dyn = m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        if fixed and dyn and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE:
            kind, kp, kv = "motor", 0.0, 0.0
        elif (
            fixed
            and dyn
            and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
            and bias[0] == 0.0
            and gain[0] > 0.0
            and bias[1] == -gain[0]
        ):
            kind, kp, kv = "position", float(gain[0]) * gear * gear, -float(bias[2]) * gear * gear
        else:
            raise ModelError(
                f"{path}: actuator '{name}' on joint '{jname}' is neither a position servo "
                f"(<position kp kv>) nor a motor (<motor>): walker drives those two kinds"
            )
        if kind == "motor" and gain[0] != 1.0:
            gear = gear * float(gain[0])  # a motor's gain acts as a gear
        limit = math.inf
        if m.actuator_forcelimited[a]:
            lo, hi = m.actuator_forcerange[a]
            limit = min(limit, abs(gear) * min(abs(float(lo)), abs(float(hi))))
        if kind == "motor" and m.actuator_ctrllimited[a]:  # ctrl is the torque over the gear
            lo, hi = m.actuator_ctrlrange[a]
            limit = min(limit, abs(gear) * min(abs(float(lo)), abs(float(hi))))
        if m.jnt_actfrclimited[joint]:
            lo, hi = m.jnt_actfrcrange[joint]
            limit = min(limit, min(abs(float(lo)), abs(float(hi))))
        ctrl = (
            (float(m.actuator_ctrlrange[a, 0]), float(m.actuator_ctrlrange[a, 1]))
            if m.actuator_ctrllimited[a]
            else None
        )
        by_joint[joint] = Actuator(name, kind, kp, kv, gear, ctrl, limit, a)
    missing = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in hinges if j not in by_joint]
    if missing:
        raise ModelError(
            f"{path}: joints without an actuator: {', '.join(missing)}; walker drives every "
            f"hinge (give each a <position> or <motor> actuator)"
        )
    return by_joint


def _path_joints(m: mujoco.MjModel, base: int, body: int) -> list[int]:
    """The joints on the tree path from ``base`` (excluded) down to ``body``, base first."""
    joints: list[int] = []
    b = body
    while b != base:
        if b == 0:
            return []
        own = list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])))
        joints = own + joints
        b = int(m.body_parentid[b])
    return joints


def _is_collision(m: mujoco.MjModel, g: int, paired: set[int]) -> bool:
    return bool(m.geom_contype[g] or m.geom_conaffinity[g]) or g in paired


def _welded_bodies(m: mujoco.MjModel, body: int) -> list[int]:
    """``body`` and its descendants joined to it without a joint (rigidly part of it)."""
    out = [body]
    for b in range(m.nbody):
        if b != body and m.body_jntnum[b] == 0:
            p = b
            while p != 0 and m.body_jntnum[p] == 0 and p != body:
                p = int(m.body_parentid[p])
            if p == body:
                out.append(b)
    return out


def _geom_points(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> NDArray[np.float64]:
    """Points on the geom's surface in world coordinates, enough to find its lowest ones."""
    import mujoco

    kind = int(m.geom_type[g])
    size = m.geom_size[g]
    pos, rot = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = signs * size
    elif kind in (int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)):
        ends = [np.zeros(3)]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            ends = [np.array([0.0, 0.0, -size[1]]), np.array([0.0, 0.0, size[1]])]
        # the lowest point of each end's sphere, in world: centre minus the radius along z
        world = np.array([pos + rot @ e - np.array([0.0, 0.0, size[0]]) for e in ends])
        return world
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        angles = np.linspace(0.0, 2.0 * np.pi, _SAMPLES, endpoint=False)
        ring = np.stack([size[0] * np.cos(angles), size[0] * np.sin(angles)], axis=1)
        local = np.vstack(
            [np.column_stack([ring, np.full(_SAMPLES, z)]) for z in (-size[1], size[1])]
        )
    elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        u = np.linspace(0.0, 2.0 * np.pi, _SAMPLES, endpoint=False)
        v = np.linspace(0.0, np.pi, _SAMPLES)
        uu, vv = np.meshgrid(u, v)
        local = np.stack(
            [size[0] * np.cos(uu) * np.sin(vv), size[1] * np.sin(uu) * np.sin(vv),
             size[2] * np.cos(vv)], axis=-1,
        ).reshape(-1, 3)  # fmt: skip
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = int(m.geom_dataid[g])
        start, count = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        local = np.asarray(m.mesh_vert[start : start + count], dtype=float)
    else:
        raise ModelError(
            f"geom {_name(m, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom')} of type "
            f"{mujoco.mjtGeom(kind).name} cannot be a sole"
        )
    return pos + local @ rot.T


def _closest_point_to_lines(
    points: list[NDArray[np.float64]], axes: list[NDArray[np.float64]]
) -> NDArray[np.float64]:
    """The point nearest (least squares) to the lines through ``points`` along ``axes``; with
    parallel lines, the one nearest their points' mean."""
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for p, e in zip(points, axes, strict=True):
        e = e / np.linalg.norm(e)
        proj = np.eye(3) - np.outer(e, e)
        a += proj
        b += proj @ p
    mean = np.mean(points, axis=0)
    # a small pull to the mean settles the direction the lines leave free
    return np.linalg.solve(a + 1e-9 * np.eye(3), b + 1e-9 * mean)


def _snap_rotation(rot: NDArray[np.float64]) -> NDArray[np.float64]:
    """``rot`` rounded to a signed permutation when it is one to ``SNAP_TOLERANCE``."""
    snapped = np.round(rot)
    if np.abs(snapped).sum() == 3.0 and np.max(np.abs(rot - snapped)) < SNAP_TOLERANCE:
        return snapped + 0.0  # -0.0 to 0.0
    return rot


def _round(values: Any) -> Any:
    out = np.round(np.asarray(values, dtype=float), GEOMETRY_DIGITS) + 0.0
    return out


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The convex hull's vertices of 2-D points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _polygon_area(vertices: NDArray[np.float64]) -> float:
    if len(vertices) < 3:
        return 0.0
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass
class _Context:
    """What the analysis steps share: the file, the compiled model and its home state."""

    path: Path
    m: Any
    d: Any
    base: int
    hinges: list[int]
    paired: set[int]
    floor_geoms: list[int]


def _find_feet(ctx: _Context, left: str | None, right: str | None) -> tuple[int, int]:
    """The left and right foot bodies: named, or the lowest bodies of the two leg chains."""
    import mujoco

    m, d, path = ctx.m, ctx.d, ctx.path
    named = {}
    for side, name in (("left", left), ("right", right)):
        if name is None:
            continue
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            bodies = ", ".join(
                _name(m, mujoco.mjtObj.mjOBJ_BODY, i, "body") for i in range(1, m.nbody)
            )
            raise ModelError(
                f"{path}: robot.{side}_foot: no body named '{name}' (bodies: {bodies})"
            )
        if not _path_joints(m, ctx.base, b):
            raise ModelError(
                f"{path}: robot.{side}_foot: body '{name}' is not below the floating base "
                f"'{_name(m, mujoco.mjtObj.mjOBJ_BODY, ctx.base, 'body')}' through joints"
            )
        named[side] = b
    if len(named) == 2:
        return named["left"], named["right"]
    # the bodies with collision geometry near the robot's lowest point at home
    lowest: dict[int, float] = {}
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if b == 0 or m.body_rootid[b] != m.body_rootid[ctx.base]:
            continue
        if not _is_collision(m, g, ctx.paired):
            continue
        z = float(np.min(_geom_points(m, d, g)[:, 2])) if _supported(m, g) else math.inf
        lowest[b] = min(lowest.get(b, math.inf), z)
    if not lowest:
        raise ModelError(f"{path}: the robot has no collision geometry; its feet cannot be found")
    floor = min(lowest.values())
    low = [b for b, z in lowest.items() if z <= floor + FOOT_LOW_TOLERANCE]
    # a foot is the body of its chain nearest the base among the low ones (a toe below it is
    # part of the same foot); chains are told apart by the first joint below the base
    chains: dict[int, int] = {}
    for b in low:
        joints = _path_joints(m, ctx.base, b)
        if not joints:
            continue
        first = joints[0]
        if first not in chains or len(_path_joints(m, ctx.base, chains[first])) > len(joints):
            chains[first] = b
    feet = list(chains.values())
    # one joint shared by both legs (a waist) puts both feet in one chain: split by side
    if len(feet) < 2 and len(low) >= 2:
        base_rot = d.xmat[ctx.base].reshape(3, 3)
        lateral = {b: float((base_rot.T @ (d.xpos[b] - d.xpos[ctx.base]))[1]) for b in low}
        feet = [max(low, key=lateral.get), min(low, key=lateral.get)]
        if lateral[feet[0]] <= 0.0 or lateral[feet[1]] >= 0.0:
            feet = []
    base_rot = d.xmat[ctx.base].reshape(3, 3)

    def lateral_of(b: int) -> float:
        return float((base_rot.T @ (d.xpos[b] - d.xpos[ctx.base]))[1])

    if len(feet) == 2 and len(named) == 1:
        side, body = next(iter(named.items()))
        other = [b for b in feet if b != body]
        feet = [body, other[0]] if side == "left" else [other[0], body]
        return feet[0], feet[1]
    if len(feet) != 2:
        found = ", ".join(_name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in feet) or "none"
        raise ModelError(
            f"{path}: cannot tell the two feet apart (lowest bodies with collision geometry at "
            f"home: {found}); name them with robot.left_foot and robot.right_foot"
        )
    feet.sort(key=lateral_of, reverse=True)
    if named:
        side, body = next(iter(named.items()))
        other = feet[1] if feet[0] == body else feet[0]
        return (body, other) if side == "left" else (other, body)
    return feet[0], feet[1]


def _supported(m: mujoco.MjModel, g: int) -> bool:
    import mujoco

    return int(m.geom_type[g]) not in (
        int(mujoco.mjtGeom.mjGEOM_PLANE),
        int(mujoco.mjtGeom.mjGEOM_HFIELD),
    )


def _sole(
    ctx: _Context, body: int, side: str
) -> tuple[NDArray, NDArray, NDArray, list[str], list[str], float]:
    """(sole position in the foot frame, sole rotation (sole to foot), hull in the sole frame,
    the sole geoms, every collision geom of the foot, the sole's height above z = 0 at home)."""
    import mujoco

    m, d, path = ctx.m, ctx.d, ctx.path
    bodies = set(_welded_bodies(m, body))
    geoms = [
        g
        for g in range(m.ngeom)
        if int(m.geom_bodyid[g]) in bodies and _is_collision(m, g, ctx.paired) and _supported(m, g)
    ]
    name = _name(m, mujoco.mjtObj.mjOBJ_BODY, body, "body")
    if not geoms:
        raise ModelError(
            f"{path}: the {side} foot '{name}' has no collision geometry (geoms with contype or "
            f"conaffinity, or in a <pair>): walker needs its sole"
        )
    foot_pos, foot_rot = d.xpos[body].copy(), d.xmat[body].reshape(3, 3).copy()
    base_rot = d.xmat[ctx.base].reshape(3, 3)
    # the sole frame: the base's axes at home, in the foot's frame
    sole_rot = _snap_rotation(foot_rot.T @ base_rot)
    points, owners = [], []
    for g in geoms:
        pts = _geom_points(m, d, g)
        points.append(pts)
        owners += [g] * len(pts)
    world = np.vstack(points)
    local = (world - foot_pos) @ foot_rot  # foot frame
    in_sole = local @ sole_rot  # sole-frame axes, origin at the foot body
    low = float(np.min(in_sole[:, 2]))
    touching = in_sole[:, 2] <= low + SOLE_CONTACT_TOLERANCE
    hull = _hull(in_sole[touching, :2])
    if len(hull) < 3 or _polygon_area(hull) < 1e-6:
        raise ModelError(
            f"{path}: the {side} foot '{name}': its sole (the collision points that touch the "
            f"floor at home) is a point or a line, not an area: walker needs a flat sole"
        )
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    centre = 0.5 * (lo + hi)
    origin_sole = np.array([centre[0], centre[1], low])
    sole_position = _round(sole_rot @ origin_sole)
    polygon = _round(hull - centre)
    sole_geoms = sorted({_name(m, mujoco.mjtObj.mjOBJ_GEOM, owners[i], "geom")
                         for i in np.flatnonzero(touching)})  # fmt: skip
    names = [_name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in geoms]
    height = float(np.min(world[:, 2]))
    return sole_position, sole_rot, polygon, sole_geoms, names, height


def _axis_world(m: mujoco.MjModel, d: mujoco.MjData, j: int) -> tuple[NDArray, NDArray]:
    return d.xanchor[j].copy(), d.xaxis[j].copy()


def _leg_geometry(
    ctx: _Context, hips: list[int], knees: list[int], ankle_point: NDArray, ground: float
) -> tuple[LegGeometry, NDArray]:
    """The leg's dimensions at home, and its hip point in the base frame."""
    m, d = ctx.m, ctx.d
    base_pos, base_rot = d.xpos[ctx.base], d.xmat[ctx.base].reshape(3, 3)
    hip_lines = [_axis_world(m, d, j) for j in hips]
    hip = _round(_closest_point_to_lines([p for p, _ in hip_lines], [a for _, a in hip_lines]))
    knee_anchor, knee_axis = _axis_world(m, d, knees[0])
    knee_axis = knee_axis / np.linalg.norm(knee_axis)

    def off_axis(p: NDArray) -> tuple[float, float]:
        r = p - knee_anchor
        along = float(r @ knee_axis)
        return along, float(np.linalg.norm(r - along * knee_axis))

    hip_along, thigh = off_axis(hip)
    ankle_along, shank = off_axis(ankle_point)
    hip_base = base_rot.T @ (hip - base_pos)
    geometry = LegGeometry(
        hip_lateral=float(_round(abs(hip_base[1]))),
        hip_height=float(_round(hip[2] - ground)),
        thigh=float(_round(thigh)),
        shank=float(_round(shank)),
        ankle_height=0.0,  # filled by the caller, in the foot's own frame
        knee_offset=float(_round(abs(hip_along - ankle_along))),
    )
    return geometry, hip_base


def _home(ctx: _Context, key: str | None) -> None:
    """Put ``ctx.d`` in the home posture: keyframe ``key`` (or qpos0 when None)."""
    import mujoco

    m, d = ctx.m, ctx.d
    if key is None:
        mujoco.mj_resetData(m, d)
    else:
        mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
    mujoco.mj_forward(m, d)


def _computed_home(
    ctx: _Context, feet: tuple[int, int], legs: list[list[int]], start: NDArray | None = None
) -> None:
    """A home posture from ``start`` (default: the model's zero posture): each knee bent
    ``HOME_KNEE_BEND`` (the way it bends), the hip and ankle joints putting each foot back where
    it was (x, y, orientation), every other joint as it was, and the base lowered until the
    soles stand on z = 0."""
    import mujoco

    m, d = ctx.m, ctx.d
    mujoco.mj_resetData(m, d)
    if start is not None:
        d.qpos[:] = start
    mujoco.mj_forward(m, d)
    targets = [(d.xpos[f].copy(), d.xmat[f].copy()) for f in feet]
    for leg in legs:
        for knee in leg[3:-2]:
            lo, hi = m.jnt_range[knee] if m.jnt_limited[knee] else (-math.pi, math.pi)
            now = float(d.qpos[m.jnt_qposadr[knee]])
            sign = math.copysign(1.0, now) if now != 0.0 else (1.0 if hi >= abs(lo) else -1.0)
            d.qpos[m.jnt_qposadr[knee]] = min(max(sign * HOME_KNEE_BEND, lo), hi)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    current, wanted, inverse, error_quat = (np.zeros(4) for _ in range(4))
    turn = np.zeros(3)
    for foot, (position, rotation), leg in zip(feet, targets, legs, strict=True):
        moving = [j for j in leg if j not in leg[3:-2]]  # hips and ankles
        cols = [int(m.jnt_dofadr[j]) for j in moving]
        mujoco.mju_mat2Quat(wanted, rotation)
        for _ in range(50):
            mujoco.mj_kinematics(m, d)
            mujoco.mju_mat2Quat(current, d.xmat[foot])
            mujoco.mju_negQuat(inverse, current)
            mujoco.mju_mulQuat(error_quat, wanted, inverse)
            mujoco.mju_quat2Vel(turn, error_quat, 1.0)
            error = np.concatenate([(position - d.xpos[foot])[:2], turn])
            if np.max(np.abs(error)) < 1e-12:
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacBody(m, d, jp, jr, foot)
            jac = np.vstack([jp[:2, cols], jr[:, cols]])
            step = np.linalg.lstsq(jac, error, rcond=None)[0]
            for c, j in enumerate(moving):
                d.qpos[m.jnt_qposadr[j]] += step[c]
    mujoco.mj_forward(m, d)
    lowest = min(
        float(np.min(_geom_points(m, d, g)[:, 2]))
        for g in range(m.ngeom)
        if int(m.geom_bodyid[g]) in {b for f in feet for b in _welded_bodies(m, f)}
        and _is_collision(m, g, ctx.paired)
        and _supported(m, g)
    )
    base_qadr = int(m.jnt_qposadr[m.body_jntadr[ctx.base]])
    d.qpos[base_qadr + 2] -= lowest
    mujoco.mj_forward(m, d)


def _knee_bend(m: mujoco.MjModel, d: mujoco.MjData, knee: int) -> float:
    return abs(float(d.qpos[m.jnt_qposadr[knee]]))


def _authority(m, d, j: int, act: Actuator, signed: float, drive: str) -> tuple[float, str]:
    """The most torque [N m] joint ``j``'s actuator gives in the direction of ``signed`` at the
    state ``d``: its force limit, and on a servo driven as it is (drive ``servo``) ``kp`` times
    the room between the joint's angle and its reference range's end; and why, when the servo's
    room is the bound."""
    limit, why = act.torque_limit, ""
    if drive == "servo" and act.kind == "position" and act.ctrl_range is not None:
        q = float(d.qpos[m.jnt_qposadr[j]])
        ends = sorted(c / act.gear for c in act.ctrl_range)  # the reference's range [rad]
        room = max(ends[1] - q if signed > 0.0 else q - ends[0], 0.0)
        if act.kp * room < limit:
            limit = act.kp * room
            why = f" (a servo of kp {act.kp:g} N m/rad {room:.2f} rad from its range's end)"
    return limit, why


def _worst(m, d, tau, joints: list[int], actuators, drive: str):
    """The joint whose torque need in ``tau`` exceeds its actuator's authority most, or None."""
    worst = None
    for j in joints:
        signed = float(tau[m.jnt_dofadr[j]])
        need = abs(signed)
        limit, why = _authority(m, d, j, actuators[j], signed, drive)
        if need > limit and (worst is None or need / max(limit, 1e-12) > worst[0]):
            worst = (need / max(limit, 1e-12), j, need, limit, why)
    return worst


def _refuse_short(ctx: _Context, tau, joints: list[int], actuators, drive: str, what: str,
                  doing: str) -> None:  # fmt: skip
    """Raise ``what`` naming the joint whose need in ``tau`` (``doing`` something) its actuator
    gives least of (``_worst``), if any."""
    import mujoco

    worst = _worst(ctx.m, ctx.d, tau, joints, actuators, drive)
    if worst is not None:
        _, j, need, limit, why = worst
        name = _name(ctx.m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
        raise ModelError(
            f"{ctx.path}: {what}: joint '{name}' needs {need:.1f} N m {doing} and its actuator "
            f"gives at most {limit:.1f} N m{why}"
        )


def _torque_check(
    ctx: _Context, feet: tuple[int, int], joints: list[int], actuators, drive: str
) -> None:
    """Refuse a robot whose actuators cannot hold it at home: the joint torques of standing
    (gravity against the soles' least-norm wrenches that carry the base) beyond what each
    actuator gives (``_authority``)."""
    import mujoco

    m, d = ctx.m, ctx.d
    mujoco.mj_forward(m, d)
    bias = d.qfrc_bias.copy()  # gravity at rest
    jacs = []
    for foot in feet:
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jp, jr, foot)
        jacs.append(np.vstack([jp, jr]))
    jc = np.vstack(jacs)  # (12, nv)
    base_dofs = slice(0, 6)
    f = np.linalg.lstsq(jc[:, base_dofs].T, bias[base_dofs], rcond=None)[0]
    tau = bias - jc.T @ f
    _refuse_short(ctx, tau, joints, actuators, drive, "the actuators cannot hold the robot at "
                  "home", "to stand")  # fmt: skip


# walker balances on its ankles: the stance ankle must put the centre of pressure anywhere over the
# middle of the sole, this fraction of its half-length and half-width about its centre (25 mm on a
# 0.2 m sole: the bundled walks' desired ZMP stays within 5-8 mm RMS of the reference)
ANKLE_REACH = 0.25
_COP_POINTS = (("its centre", 0.0, 0.0), ("the front", 1.0, 0.0), ("the back", -1.0, 0.0),
               ("the left", 0.0, 1.0), ("the right", 0.0, -1.0))  # fmt: skip


def _ankle_check(ctx: _Context, feet, actuators, drive: str) -> None:
    """Refuse a robot whose ankles cannot carry its weight on one sole with the centre of pressure
    over the middle of the sole (its centre, and ``ANKLE_REACH`` of the way to each edge): each
    ankle joint's torque of the foot's own gravity against the whole weight at such a point (what
    the joint carries whatever the rest of the body does, the foot being all that is below it)
    beyond what its actuator gives (``_authority``). A stance ankle that cannot move the centre
    of pressure there cannot balance the robot: soft ankle servos with little room in their
    range, as a copy of the bundled humanoid with its servos a quarter as stiff (the ankle could
    carry the weight only 10 mm ahead of the sole's centre), fall as they first stand on one
    foot, and walk with the ankles alone made stiffer."""
    import mujoco

    m, d = ctx.m, ctx.d
    weight = float(m.body_subtreemass[ctx.base]) * float(-m.opt.gravity[2])
    for body, ankles, sole_position, sole_rotation, polygon in feet:
        rotation = d.xmat[body].reshape(3, 3)
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        half = 0.5 * (hi - lo) * ANKLE_REACH
        for where, fx, fy in _COP_POINTS:
            local = np.asarray(sole_position) + np.asarray(sole_rotation) @ np.array(
                [fx * half[0], fy * half[1], 0.0]
            )
            point = d.xpos[body] + rotation @ local
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jp, jr, point, body)
            tau = d.qfrc_bias - jp.T @ np.array([0.0, 0.0, weight])
            doing = (
                f"to carry the weight with the centre of pressure at {where} of the sole's "
                f"middle ({ANKLE_REACH:g} of the way to its edges)"
            )
            _refuse_short(ctx, tau, ankles, actuators, drive, "the ankles cannot balance the "
                          "robot on one foot", doing)  # fmt: skip


def _floor_contact_check(ctx: _Context, feet_geoms: list[list[int]], has_floor: bool) -> None:
    """Refuse soles that cannot touch the floor (collision masks and pairs)."""
    import mujoco

    m, path = ctx.m, ctx.path
    if not has_floor:
        return  # walker's ground plane gets what it needs (make_spec)
    pairs = {(int(m.pair_geom1[i]), int(m.pair_geom2[i])) for i in range(m.npair)}
    for side, geoms in zip(SIDES, feet_geoms, strict=True):
        touches = False
        for g in geoms:
            for f in ctx.floor_geoms:
                masks = (m.geom_contype[g] & m.geom_conaffinity[f]) or (
                    m.geom_contype[f] & m.geom_conaffinity[g]
                )
                if masks or (g, f) in pairs or (f, g) in pairs:
                    touches = True
        if not touches:
            names = ", ".join(_name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in geoms)
            raise ModelError(
                f"{path}: the {side} sole ({names}) has no contact with the floor: its "
                f"contype/conaffinity match no floor geom and no <pair> joins them"
            )


def _floating_base(file: Path, m: mujoco.MjModel) -> tuple[int, list[int]]:
    """The floating base body and the hinges: refuses anything but one free joint and hinges."""
    import mujoco

    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise ModelError(f"{file}: expected one free joint (the floating base), found {len(free)}")
    base = int(m.jnt_bodyid[free[0]])
    others = [j for j in range(m.njnt) if j != free[0]]
    bad = [j for j in others if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE]
    if bad:
        j = bad[0]
        raise ModelError(
            f"{file}: joint '{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, 'joint')}' is a "
            f"{mujoco.mjtJoint(m.jnt_type[j]).name[6:].lower()} joint; walker drives hinges only"
        )
    return base, others


def _home_keyframe(ctx: _Context, key_sizes: list[int]) -> tuple[int | None, str | None]:
    """The home keyframe's index and name ("home", else the first; None without keyframes),
    with ``ctx.d`` put in it (or in qpos0). ``key_sizes`` are the keyframes' qpos lengths as
    written: MuJoCo pads a short keyframe with qpos0, which hides a mistake, so it is refused."""
    import mujoco

    m, d, file = ctx.m, ctx.d, ctx.path
    keys = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(m.nkey)]
    home_key_index = keys.index("home") if "home" in keys else (0 if m.nkey else None)
    key = None if home_key_index is None else (keys[home_key_index] or str(home_key_index))
    if home_key_index is not None:  # MuJoCo pads a short keyframe with qpos0: refuse it
        given = key_sizes[home_key_index]
        if given != m.nq:
            raise ModelError(
                f"{file}: keyframe '{key}' has {given} qpos values, the model has nq {m.nq} "
                f"(7 for the free joint and one per hinge)"
            )
    if home_key_index is not None:
        mujoco.mj_resetDataKeyframe(m, d, home_key_index)
        mujoco.mj_forward(m, d)
    else:
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
    return home_key_index, key


def _check_foot_geometry(ctx: _Context, feet: tuple[int, int]) -> None:
    """Refuse a foot body without collision geometry (it has no sole to stand on)."""
    import mujoco

    m, file = ctx.m, ctx.path
    for side, body in zip(SIDES, feet, strict=True):
        if not any(
            int(m.geom_bodyid[g]) in _welded_bodies(m, body) and _is_collision(m, g, ctx.paired)
            for g in range(m.ngeom)
        ):
            name = _name(m, mujoco.mjtObj.mjOBJ_BODY, body, "body")
            raise ModelError(
                f"{file}: the {side} foot '{name}' has no collision geometry (geoms with contype "
                f"or conaffinity, or in a <pair>): walker needs its sole"
            )


def _legs(ctx: _Context, feet: tuple[int, int]) -> list[list[int]]:
    """Each leg's joints, hip first: the base-to-foot path without the joints both paths share
    (a waist); refuses a leg of fewer than six (three at the hip, a knee, two at the ankle)."""
    import mujoco

    m, file = ctx.m, ctx.path
    paths = [_path_joints(m, ctx.base, b) for b in feet]
    shared = set(paths[0]) & set(paths[1])
    legs = [[j for j in p if j not in shared] for p in paths]
    for side, leg, body in zip(SIDES, legs, feet, strict=True):
        if len(leg) < 6:
            names = ", ".join(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in leg)
            raise ModelError(
                f"{file}: the {side} leg (to '{_name(m, mujoco.mjtObj.mjOBJ_BODY, body, 'body')}')"
                f" has {len(leg)} joints ({names or 'none'}); walker needs at least 6 (three at "
                f"the hip, a knee, two at the ankle)"
            )
    return legs


def _home_posture(
    ctx: _Context,
    feet: tuple[int, int],
    legs: list[list[int]],
    home_key_index: int | None,
    key: str | None,
) -> str:
    """Put ``ctx.d`` in the home posture walker walks from; returns where it comes from.

    Walking needs room to stretch the legs: without a keyframe the posture is computed, and a
    keyframe whose knees bend less than a computed posture's is bent to it (its other joints
    kept)."""
    m, d = ctx.m, ctx.d
    home_source = f"keyframe '{key}'" if home_key_index is not None else "computed"
    bend = min(_knee_bend(m, d, j) for leg in legs for j in leg[3:-2])
    if home_key_index is None:
        _computed_home(ctx, feet, legs)
    elif bend < HOME_KNEE_BEND - 1e-9:
        home_source = (
            f"keyframe '{key}' with the knees bent from {bend:.2f} to {HOME_KNEE_BEND:g} rad"
        )
        _computed_home(ctx, feet, legs, d.qpos.copy())
    return home_source


def _foot_frames(
    ctx: _Context, feet: tuple[int, int], legs: list[list[int]]
) -> tuple[list[tuple], list[float], list[list[int]]]:
    """Each foot's sole and ankle at home, the soles' heights and their geom ids.

    A foot's tuple is (side, body, leg, sole position, sole rotation, sole polygon, sole geoms,
    collision geoms, ankle in the foot frame, ankle in the world, ankle in the sole frame); the
    ankle is the point nearest the two ankle axes, rounded in the foot's frame."""
    import mujoco

    m, d = ctx.m, ctx.d
    frames = []
    heights = []
    sole_geoms = []
    for side, body, leg in zip(SIDES, feet, legs, strict=True):
        sole_pos, sole_rot, polygon, geoms, collision, height = _sole(ctx, body, side)
        heights.append(height)
        sole_geoms.append([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms])
        foot_pos, foot_rot = d.xpos[body], d.xmat[body].reshape(3, 3)
        ankle_lines = [_axis_world(m, d, j) for j in leg[-2:]]
        ankle_world = _closest_point_to_lines(
            [p for p, _ in ankle_lines], [a for _, a in ankle_lines]
        )
        ankle_local = _round(foot_rot.T @ (ankle_world - foot_pos))
        ankle_world = foot_pos + foot_rot @ ankle_local
        # the ankle point from the sole centre, in the sole's own frame
        ankle_in_sole = _round(sole_rot.T @ (ankle_local - sole_pos))
        frames.append((side, body, leg, sole_pos, sole_rot, polygon, geoms, collision,
                       ankle_local, ankle_world, ankle_in_sole))  # fmt: skip
    return frames, heights, sole_geoms


def _built_foot(
    ctx: _Context, frame: tuple, ground: float, com_base: NDArray
) -> tuple[Foot, NDArray]:
    """The ``Foot`` of one of ``_foot_frames``' tuples, and its hip point in the base frame
    (the leg's lengths measured down to ``ground``, the hip's forward offset from the COM)."""
    import mujoco

    m = ctx.m
    side, body, leg, sole_pos, sole_rot, polygon, geoms, collision, ankle_local, ankle_world, \
        ankle_in_sole = frame  # fmt: skip
    names = tuple(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in leg)
    geometry, hip_base = _leg_geometry(ctx, leg[:3], leg[3:-2], ankle_world, ground)
    geometry = replace(
        geometry,
        ankle_height=float(ankle_in_sole[2]),
        hip_forward=round(float(hip_base[0] - com_base[0]), HEIGHT_DIGITS) + 0.0,
        ankle_forward=float(ankle_in_sole[0]),
        ankle_outward=float(ankle_in_sole[1]) * SIDE_SIGN[side] + 0.0,
    )
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    foot = Foot(
        side=side,
        sign=SIDE_SIGN[side],
        body=_name(m, mujoco.mjtObj.mjOBJ_BODY, body, "body"),
        leg_joints=names,
        hip_joints=names[:3],
        knee_joints=names[3:-2],
        ankle_joints=names[-2:],
        sole_position=tuple(float(v) for v in sole_pos),
        sole_rotation=tuple(tuple(float(v) for v in row) for row in sole_rot),
        ankle_position=tuple(float(v) for v in ankle_local),
        sole_polygon=tuple((float(x), float(y)) for x, y in polygon),
        half_length=float(_round(0.5 * (hi[0] - lo[0]))),
        half_width=float(_round(0.5 * (hi[1] - lo[1]))),
        sole_geoms=tuple(geoms),
        collision_geoms=tuple(collision),
        leg=geometry,
    )  # fmt: skip
    return foot, hip_base


def _hip_yaw(ctx: _Context, legs: list[list[int]]) -> tuple[list[float], list[str]]:
    """Each leg's hip yaw limit [rad] and joint: its hip joint nearest the vertical, where it
    is limited and within about 25 degrees of vertical (turning checks the limit)."""
    import mujoco

    m, d = ctx.m, ctx.d
    yaw_limits, yaw_joints = [], []
    for leg in legs:
        vertical = max(leg[:3], key=lambda j: abs(float(d.xaxis[j][2])))
        if m.jnt_limited[vertical] and abs(float(d.xaxis[vertical][2])) > 0.9:
            lo, hi = m.jnt_range[vertical]
            yaw_limits.append(min(abs(float(lo)), abs(float(hi))))
            yaw_joints.append(_name(m, mujoco.mjtObj.mjOBJ_JOINT, vertical, "joint"))
    return yaw_limits, yaw_joints


def _joints(ctx: _Context, actuators: dict[int, Actuator], home_qpos: NDArray) -> tuple[Joint, ...]:
    """Every hinge's ``Joint``: range, armature, damping, home angle, actuator, indices, and
    its inertia (the mass matrix's diagonal at the home posture)."""
    import mujoco

    m, d = ctx.m, ctx.d
    mujoco.mj_forward(m, d)
    mass_matrix = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass_matrix)
    return tuple(
        Joint(
            name=_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"),
            lower=float(m.jnt_range[j, 0]) if m.jnt_limited[j] else -math.inf,
            upper=float(m.jnt_range[j, 1]) if m.jnt_limited[j] else math.inf,
            armature=float(m.dof_armature[m.jnt_dofadr[j]]),
            damping=float(m.dof_damping[m.jnt_dofadr[j]]),
            inertia=float(mass_matrix[m.jnt_dofadr[j], m.jnt_dofadr[j]]),
            home=float(home_qpos[m.jnt_qposadr[j]]),
            actuator=actuators[j],
            qpos_index=int(m.jnt_qposadr[j]),
            dof_index=int(m.jnt_dofadr[j]),
        )
        for j in ctx.hinges
    )


def _robot_bodies(ctx: _Context) -> tuple[str, ...]:
    """The names of the robot's named bodies (those of the base's tree), in model order."""
    import mujoco

    m = ctx.m
    root = int(m.body_rootid[ctx.base])
    return tuple(
        _name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body")
        for b in range(1, m.nbody)
        if int(m.body_rootid[b]) == root and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
    )


@functools.lru_cache(maxsize=16)
def _load(path: str, left_foot: str | None, right_foot: str | None, stamp: tuple) -> RobotModel:
    """Read, check and measure the robot in ``path`` (cached while ``stamp`` is unchanged).

    The steps run in a fixed order, each refusing what it cannot use with a ``ModelError``: the
    joints and actuators, the home keyframe, the feet and legs, the home posture, the soles and
    ankles, the floor contact, the joint torques, then what the model records."""
    import mujoco

    file = Path(path)
    spec = _prepared_spec(file)
    key_sizes = [len(k.qpos) for k in spec.keys]  # as written (compiling pads them)
    has_floor = not any(g.name == "walker_floor" for g in _world_geoms(spec))
    m = _compile(spec, file)
    d = mujoco.MjData(m)
    base, hinges = _floating_base(file, m)
    actuators = _actuators(m, file, hinges)
    paired = {int(g) for g in m.pair_geom1[: m.npair]} | {int(g) for g in m.pair_geom2[: m.npair]}
    floor_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    ctx = _Context(file, m, d, base, hinges, paired, floor_geoms)
    home_key_index, key = _home_keyframe(ctx, key_sizes)
    left, right = _find_feet(ctx, left_foot, right_foot)
    _check_foot_geometry(ctx, (left, right))
    legs = _legs(ctx, (left, right))
    home_source = _home_posture(ctx, (left, right), legs, home_key_index, key)
    home_qpos = d.qpos.copy()
    mujoco.mj_forward(m, d)
    feet, heights, sole_geoms = _foot_frames(ctx, (left, right), legs)
    ground = float(_round(np.mean(heights)))
    _floor_contact_check(ctx, sole_geoms, has_floor)
    base_pos, base_rot = d.xpos[base], d.xmat[base].reshape(3, 3)
    com_base = base_rot.T @ (d.subtree_com[base] - base_pos)  # the COM in the base's frame
    built, hip_points = zip(*(_built_foot(ctx, f, ground, com_base) for f in feet), strict=True)
    mass_exact = float(m.body_subtreemass[base])
    com_exact = float(d.subtree_com[base][2]) - ground
    drive = _drive(m, file, [actuators[j] for j in hinges])
    _torque_check(ctx, (left, right), hinges, actuators, drive)
    _ankle_check(
        ctx,
        [(body, leg[-2:], sole, rot, poly) for (_, body, leg, sole, rot, poly, *_rest) in feet],
        actuators,
        drive,
    )
    yaw_limits, yaw_joints = _hip_yaw(ctx, legs)
    leg_sets = [set(leg) for leg in legs]
    joints = _joints(ctx, actuators, home_qpos)
    posture = tuple(
        _name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
        for j in hinges
        if not any(j in s for s in leg_sets)
    )
    return RobotModel(
        name=spec.modelname or file.stem,
        path=str(file),
        pinocchio_path=str(_included_robot_file(file)),
        has_floor=has_floor,
        timestep=float(spec.option.timestep),
        base_body=_name(m, mujoco.mjtObj.mjOBJ_BODY, base, "body"),
        joints=joints,
        feet=(built[0], built[1]),
        posture_joints=posture,
        home_qpos=tuple(float(v) for v in home_qpos),
        home_source=home_source,
        home_keyframe=home_key_index if home_source == f"keyframe '{key}'" else None,
        mass=round(mass_exact, MASS_DIGITS),
        mass_exact=mass_exact,
        com_height=round(com_exact, HEIGHT_DIGITS),
        com_height_exact=com_exact,
        hip_spacing=float(_round(abs(hip_points[0][1] - hip_points[1][1]))),
        hip_yaw_limit=min(yaw_limits) if len(yaw_limits) == 2 else None,
        hip_yaw_joints=tuple(yaw_joints) if len(yaw_limits) == 2 else (),
        drive=drive,
        body_names=_robot_bodies(ctx),
        ground_offset=ground,
    )


def _stamp(path: Path) -> tuple:
    """What changes when the file or a file beside it changes (the cache's key)."""
    stats = []
    for p in sorted(path.parent.glob("*.xml")):
        try:
            st = p.stat()
        except OSError:
            continue
        stats.append((p.name, st.st_mtime_ns, st.st_size))
    return tuple(stats)


def load_robot_model(
    name_or_path: str | Path = DEFAULT_ROBOT,
    left_foot: str | None = None,
    right_foot: str | None = None,
    base_dir: Path | None = None,
) -> RobotModel:
    """Read a robot from its MJCF (a bundled robot's name, or a file), once per process.

    Args:
        name_or_path: ``"biped"`` (see ``bundled_robots``) or a path to a robot or scene MJCF.
        left_foot, right_foot: the foot bodies' names, where the tree does not settle them.
        base_dir: where a relative path starts (the scenario file's directory).

    Raises:
        ModelError: naming the file and what is missing or wrong.
    """
    path = resolve_robot_path(name_or_path, base_dir)
    return _load(str(path), left_foot, right_foot, _stamp(path))

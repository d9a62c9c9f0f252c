"""Scenarios: TOML files parsed into frozen dataclasses, every field checked.

A bad file or override raises ScenarioError naming the file, the field and what is allowed.
This module is the schema and its validation; whether the robot can walk the gait (reach,
foot clearance, turns: the checks that need the robot model and a plan) is
``walker.feasibility``'s, which the loader calls.
"""

from __future__ import annotations

import math
import tomllib
import typing
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from walker.errors import ModelError, ScenarioError
from walker.paths import SCENARIO_DIR
from walker.robot_model import (
    DEFAULT_ROBOT,
    RobotModel,
    bundled_robots,
    load_robot_model,
    resolve_robot_path,
)

if TYPE_CHECKING:
    from walker.planning.footsteps import FootstepPlan

__all__ = [
    "Gait",
    "Robot",
    "Controller",
    "Noise",
    "Push",
    "Footstep",
    "StepAdjustment",
    "Simulation",
    "Scenario",
    "load_scenario",
    "bundled_scenarios",
    "parse_override",
    "MAX_STEP_LENGTH",
    "MAX_STEPS",
    "MAX_TURN_DEG",
    "ROBOT_DEFAULTS",
]

MAX_STEP_LENGTH = 3.0  # [m] field range of gait.step_length (the reach is checked on the model)
MAX_STEPS = 1000
MAX_TURN_DEG = 90.0  # [deg] field range of gait.turn (the hip's yaw range is checked on the model)
MAX_FOOTSTEP_COORDINATE = 1000.0  # [m] field range of footsteps.K.x / .y
INF = math.inf
DEFAULT_DIGITS = 4  # defaults that follow from the robot are rounded to 0.1 mm (and 0.1 mm/s)


def _f(
    default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False, doc: str = "", **kw
):
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc, **kw}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Gait:
    """Footstep and timing parameters (the paper's SL, SW, SD, SSD, DSD)."""

    steps: int = _f(10, 1, MAX_STEPS, doc="number of steps N")
    step_length: float = _f(
        None,
        -MAX_STEP_LENGTH,
        MAX_STEP_LENGTH,
        doc="SL: forward advance per step [m] (default: 2/9 of the leg length, 0.2 m on the biped)",
    )
    step_lateral: float = _f(0.0, -1.0, 1.0, doc="sideways advance per step [m]")
    step_width: float = _f(
        None,
        0.0,
        2.0,
        lo_open=True,
        doc="SW: lateral distance between feet [m] (default: the robot's hip spacing)",
    )
    step_duration: float = _f(1.0, 0.2, 5.0, doc="SD = SSD + DSD [s]")
    double_support_duration: float = _f(0.0, 0.0, 5.0, doc="DSD [s]")
    swing_height: float = _f(0.05, 0.0, 0.5, doc="swing-foot apex [m]")
    first_swing: str = _f("auto", choices=("auto", "left", "right"), doc="first foot to swing")
    turn: float = _f(
        0.0,
        -MAX_TURN_DEG,
        MAX_TURN_DEG,
        doc="heading change per step [deg], counter-clockwise; with step_length 0: in place",
    )

    @property
    def single_support_duration(self) -> float:
        return self.step_duration - self.double_support_duration


@dataclass(frozen=True)
class Robot:
    """The real robot (what the simulation does): its model file, and the LIPM's numbers.

    ``mass``, ``com_height``, ``foot_length`` and ``foot_width`` default to the model's (a
    full-body run always uses the model's, and refuses others but ``com_height``, which it
    reaches with a head payload); the lipm backend takes them as given.
    """

    model: str = _f(
        DEFAULT_ROBOT,
        doc="the robot: a bundled robot's name (walker list) or an MJCF file (a robot, or a "
        "scene that includes one), relative to the scenario file",
    )
    left_foot: str = _f("", doc="the left foot's body, where the kinematic tree does not settle it")
    right_foot: str = _f("", doc="the right foot's body, likewise")
    mass: float = _f(None, 0.0, 1000.0, lo_open=True, doc="total mass [kg] (default: the model's)")
    com_height: float = _f(
        None,
        0.0,
        3.0,
        lo_open=True,
        doc="true COM height [m] (default: the model's at home; lipm: as given; mujoco adds a "
        "head payload to reach it)",
    )
    foot_length: float = _f(
        None, 0.0, 1.0, lo_open=True, doc="sole length [m] (default: the model's)"
    )
    foot_width: float = _f(
        None, 0.0, 1.0, lo_open=True, doc="sole width [m] (default: the model's)"
    )

    @property
    def foot_bodies(self) -> tuple[str | None, str | None]:
        return self.left_foot or None, self.right_foot or None


@dataclass(frozen=True)
class Controller:
    """What planner, estimator and controller assume, and their gains."""

    com_height: float = _f(
        None,
        0.0,
        3.0,
        lo_open=True,
        doc="assumed COM height [m] (default: the model's at home, to 0.1 mm)",
    )
    control_dt: float = _f(
        None,
        0.0005,
        0.05,
        doc="control period [s] (default: 5 ms, shorter for a servo drive whose servos are "
        "faster than it resolves: ten ticks per period of their fastest mode)",
    )
    feedback: bool = _f(True, doc="LQG feedback on (false: feed-forward reference ZMP only)")
    com_boundary: str = _f(
        "continuous", choices=("continuous", "midpoint"), doc="COM boundary values"
    )
    horizon_phases: int = _f(3, 1, 50, doc="phases planned ahead of the current one")
    lqr_q: tuple[float, float, float] = _f(
        (1.0, 50.0, 100.0), 0.0, 1e9, length=3, doc="Q diag: COM, DCM, integral"
    )
    lqr_r: float = _f(100.0, 0.0, 1e9, lo_open=True, doc="R: ZMP offset weight")
    integrator: bool = _f(True, doc="integrate the DCM error")
    command_sync: float = _f(
        0.05,
        0.0,
        1.0,
        doc="per tick, pull the commanded COM state this fraction toward the estimate",
    )
    support_margin: float = _f(
        None,
        0.0,
        0.2,
        doc="keep the desired ZMP this far inside the soles [m] (default: 5 % of the sole length)",
    )
    momentum_feedforward: float = _f(
        0.5,
        0.0,
        1.0,
        doc="fraction of the commanded motion's angular-momentum ZMP offset added to the "
        "desired ZMP (full body)",
    )
    momentum_preview: float = _f(
        0.5,
        0.0,
        1.0,
        doc="fraction of the angular-momentum ZMP offset of the planned motion (full body, "
        "computed before the walk) that the COM and DCM references are planned for",
    )
    momentum_fade: tuple[float, float] = _f(
        None,
        0.0,
        1.0,
        length=2,
        doc="DCM errors over which that feed-forward fades out [m] (default: 0.15 and 0.3 of "
        "the sole length)",
    )
    touchdown_force: float = _f(
        0.5,
        0.0,
        1.0,
        doc="a swing foot whose measured vertical force reaches this fraction of the robot's "
        "weight in the last touchdown_window of its swing has landed: the double support "
        "starts at once (0: off; backends that measure foot forces)",
    )
    touchdown_window: float = _f(
        0.1, 0.0, 5.0, doc="how early before its planned touch-down a landing is detected [s]"
    )
    touchdown_on_time: float = _f(
        0.03,
        0.0,
        5.0,
        doc="a landing at most this early is on time, not detected: the swing target is then "
        "within about a millimetre of the floor [s] (less than touchdown_window)",
    )
    kalman_input: str = _f(
        "measured",
        choices=("measured", "desired"),
        doc="ZMP driving the Kalman prediction: measured when the backend measures it",
    )
    process_noise_std: float = _f(
        0.0005, 0.0, 1.0, lo_open=True, doc="Kalman process noise std per tick [m]"
    )
    measurement_noise_std: float = _f(
        0.005, 0.0, 1.0, lo_open=True, doc="Kalman measurement noise std [m]"
    )
    initial_std: float = _f(0.01, 0.0, 1.0, lo_open=True, doc="initial estimate std [m]")


@dataclass(frozen=True)
class Noise:
    """Measurement noise added to COM and DCM (bounded Gaussian, as in the paper)."""

    std: float = _f(0.0, 0.0, 1.0, doc="std [m]")
    bound: float = _f(0.05, 0.0, 1.0, doc="samples beyond +-bound are redrawn [m]")


@dataclass(frozen=True)
class Push:
    """A push on the robot: a world-frame force over a window."""

    time: float = _f(2.5, 0.0, INF, doc="start [s]")
    duration: float = _f(0.01, 0.0, 10.0, lo_open=True, doc="length [s]")
    force: tuple[float, float, float] = _f(
        (0.0, 0.0, 0.0), -1e5, 1e5, length=3, doc="world force [N]"
    )
    point: str = _f("com", doc="'com' (whole-body COM) or a body of the robot model")


@dataclass(frozen=True)
class Footstep:
    """One landing of an explicit footstep list: the sole centre and heading, world frame."""

    x: float = _f(0.0, -MAX_FOOTSTEP_COORDINATE, MAX_FOOTSTEP_COORDINATE, doc="sole centre x [m]")
    y: float = _f(0.0, -MAX_FOOTSTEP_COORDINATE, MAX_FOOTSTEP_COORDINATE, doc="sole centre y [m]")
    yaw: float = _f(0.0, -360.0, 360.0, doc="heading [deg], counter-clockwise from +x")


_FOOTSTEP_REQUIRED = ("x", "y")


@dataclass(frozen=True)
class StepAdjustment:
    """Online footstep adjustment (eq. 11 + compliance margin and slope)."""

    enabled: bool = _f(False, doc="adjust the next landing point")
    margin: float = _f(
        None, 0.0, 1.0, doc="compliance margin [m] (default: 1/8 of the sole length)"
    )
    slope: float = _f(1.2, 0.0, 10.0, doc="offset per metre of DCM error beyond the margin")
    max_offset: tuple[float, float] = _f(
        None,
        0.0,
        2.0,
        length=2,
        doc="reach limit x, y [m] about the planned landing (default: 1/9 of the leg length "
        "each: a 0.2 m step of the biped grows to 0.3 m; with timing, reach bounds the landing "
        "instead)",
    )
    reach: tuple[float, float, float] = _f(
        None,
        0.0,
        2.0,
        length=3,
        doc="timing: where a landing may go about the stance foot's centre, in its frame: at "
        "most back, forward, out [m] (and min_foot_separation in; the nominal step always may; "
        "default: 1/3, 4/9 and 1/3 of the leg length)",
    )
    lock_time: float = _f(0.1, 0.0, 5.0, doc="no changes this close to touch-down [s]")
    max_landing_speed: float = _f(
        1.0,
        0.0,
        100.0,
        lo_open=True,
        doc="without timing: how fast the landing point may move, per plane [m/s] (a late, "
        "sudden move put the swing foot down short of it, early)",
    )
    min_foot_separation: float = _f(
        None,
        0.0,
        1.0,
        doc="min lateral gap of foot centres [m] (default: 0.9 of the hip spacing)",
    )
    prediction: str = _f(
        "ankle",
        choices=("support", "ankle"),
        doc="end-of-step error: eq. 11 with the ZMP on the stance foot, or what the ankle cannot absorb",
    )
    timing: bool = _f(
        False, doc="step timing adaptation: choose the touch-down time with the landing (a QP)"
    )
    min_swing_time: float = _f(
        0.2, 0.0, 5.0, lo_open=True, doc="timing: the shortest swing the leg can make [s]"
    )
    max_swing_time: float = _f(
        2.0, 0.0, 10.0, lo_open=True, doc="timing: the longest swing a step may stretch to [s]"
    )
    max_swing_speed: float = _f(
        1.0,
        0.0,
        20.0,
        lo_open=True,
        doc="timing: mean horizontal speed of the swing foot to its landing, at most [m/s]",
    )
    weight_landing: float = _f(
        1.0, 0.0, 1e6, lo_open=True, doc="timing QP: weight on the landing offset"
    )
    weight_timing: float = _f(
        0.1, 0.0, 1e6, lo_open=True, doc="timing QP: weight on the relative change of exp(omega T)"
    )
    weight_offset: float = _f(
        10.0, 0.0, 1e6, lo_open=True, doc="timing QP: weight on the end-of-step DCM offset"
    )
    lookahead_steps: int = _f(
        2,
        1,
        2,
        doc="timing QP: steps it plans (2: the next one too, capture over two steps)",
    )


@dataclass(frozen=True)
class Simulation:
    """Simulation settings."""

    dt: float = _f(0.001, 1e-5, 0.01, doc="physics step [s]")
    settle_time: float = _f(3.0, 0.0, 60.0, doc="standing time after the last step [s]")
    seed: int = _f(0, 0, 2**63 - 1, doc="random seed")
    fall_com_error: float = _f(
        None,
        0.0,
        10.0,
        lo_open=True,
        doc="lipm: fall when the COM is this far off its reference [m] (default: half the "
        "model's COM height)",
    )


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    Besides its fields, a scenario carries the robot model's facts that the controller plans
    with, read with the robot defaults when it is made (so that the controller reads no model
    file):

    Attributes:
        hip_yaw_limit: how far each hip can turn its leg about the vertical [rad]
            (``RobotModel.hip_yaw_limit``), or None where the model has no such joint.
    """

    name: str = ""
    description: str = ""
    source: str = ""
    gait: Gait = field(default_factory=Gait)
    robot: Robot = field(default_factory=Robot)
    controller: Controller = field(default_factory=Controller)
    noise: Noise = field(default_factory=Noise)
    pushes: tuple[Push, ...] = ()
    step_adjustment: StepAdjustment = field(default_factory=StepAdjustment)
    simulation: Simulation = field(default_factory=Simulation)
    footsteps: tuple[Footstep, ...] = ()  # explicit landings; then gait.steps is their count

    def __post_init__(self) -> None:
        """Fill every field left to the robot (``None``) from the robot model (``ROBOT_DEFAULTS``)."""
        robot = self.robot_model
        for section in _ROBOT_DEFAULT_SECTIONS:
            values = getattr(self, section)
            missing = {
                f.name: ROBOT_DEFAULTS[section, f.name](robot)
                for f in fields(values)
                if getattr(values, f.name) is None
            }
            if missing:
                object.__setattr__(self, section, replace(values, **missing))
        object.__setattr__(self, "hip_yaw_limit", robot.hip_yaw_limit)

    @property
    def robot_model(self) -> RobotModel:
        """The robot this scenario walks, read from its model file (once per process)."""
        return load_robot_model(self.robot.model, *self.robot.foot_bodies)

    @property
    def walk_time(self) -> float:
        """Initial stand, N steps, final stand [s]."""
        return (self.gait.steps + 2) * self.gait.step_duration

    @property
    def total_time(self) -> float:
        return self.walk_time + self.simulation.settle_time

    def with_seed(self, seed: int) -> Scenario:
        return replace(self, simulation=replace(self.simulation, seed=seed))

    def footstep_plan(self) -> FootstepPlan:
        """The walk's footsteps: the explicit list when there is one, else the gait's generated
        steps (an arc, or a turn in place, when ``gait.turn`` is not 0)."""
        from walker.planning.footsteps import footsteps_from_list, plan_footsteps

        g = self.gait
        if self.footsteps:
            return footsteps_from_list(
                [(f.x, f.y) for f in self.footsteps],
                [math.radians(f.yaw) for f in self.footsteps],
                g.step_width,
                g.first_swing,
            )
        turn = math.radians(g.turn) if g.turn != 0 else 0.0
        return plan_footsteps(
            g.steps, g.step_length, g.step_lateral, g.step_width, g.first_swing, turn
        )


def _length(value: float) -> float:
    return round(value, DEFAULT_DIGITS)


def _step_length(robot: RobotModel) -> float:
    """2/9 of the leg on the 0.01 m lattice (the paper's 0.2 m on the biped), at most 0.8 of the
    longest step both legs reach in double support at the default step width (a robot that
    stands nearly straight-legged at home has little room)."""
    width = _step_width(robot)
    longest = math.inf
    for foot in robot.feet:
        leg = foot.leg
        dy = 0.5 * width + leg.ankle_outward - leg.hip_lateral
        room = leg.reach**2 - (leg.hip_height - leg.ankle_height) ** 2 - dy**2
        half = math.sqrt(max(room, 0.0)) - abs(leg.ankle_forward - leg.hip_forward)
        longest = min(longest, 2.0 * max(half, 0.0))
    return round(min(2.0 / 9.0 * robot.leg_length, 0.8 * longest), 2)


def _step_width(robot: RobotModel) -> float:
    """The hip spacing on the 0.01 m lattice, at least a sole width (the feet must not touch)."""
    width = round(max(robot.hip_spacing, robot.foot_width), 2)
    return width if width >= robot.foot_width else round(width + 0.01, 2)


# Control periods walker picks from: each divides every duration on a 10 ms lattice and is a
# whole number of the default 1 ms physics steps
CONTROL_PERIODS_S = (0.005, 0.002, 0.001)
# [samples] per period of the robot's fastest servo mode, at least
SAMPLES_PER_SERVO_PERIOD = 10.0


def _control_dt(robot: RobotModel) -> float:
    """The longest of ``CONTROL_PERIODS_S`` that samples the fastest mode of the robot's own
    servos (``RobotModel.servo_frequency``) ``SAMPLES_PER_SERVO_PERIOD`` times a period.

    A servo drive's command is held over the tick, its torques computed from the state at the
    tick's start (the ankle's torque source, the damping sent through the reference, the
    inverse dynamics of the commanded motion): on a servo faster than the tick resolves, that
    sampled feedback oscillates at the tick rate and grows (on a humanoid of kp 500 servos,
    modes of 220 rad/s, the torques alternate tick to tick and grow until it falls at 5 ms; it
    walks at 2 ms). Impedance drives, walker's own servos ramped within the physics step, keep
    the longest.
    """
    frequency = robot.servo_frequency
    for period in CONTROL_PERIODS_S:
        if frequency * period <= 2.0 * math.pi / SAMPLES_PER_SERVO_PERIOD:
            return period
    return CONTROL_PERIODS_S[-1]


# The defaults that follow from the robot (a field left None), stated relative to it: on the
# bundled biped (leg 0.9 m, sole 0.2 x 0.095 m, hips 0.1 m apart, COM 1.0 m) they are the
# numbers the paper's experiments use.
ROBOT_DEFAULTS: dict[tuple[str, str], Any] = {
    ("gait", "step_length"): _step_length,
    ("gait", "step_width"): _step_width,
    ("robot", "mass"): lambda r: r.mass,
    ("robot", "com_height"): lambda r: r.com_height,
    ("robot", "foot_length"): lambda r: r.foot_length,
    ("robot", "foot_width"): lambda r: r.foot_width,
    ("controller", "com_height"): lambda r: r.com_height,
    ("controller", "control_dt"): _control_dt,
    ("controller", "support_margin"): lambda r: _length(0.05 * r.foot_length),
    ("controller", "momentum_fade"): lambda r: (
        _length(0.15 * r.foot_length),
        _length(0.3 * r.foot_length),
    ),
    ("step_adjustment", "margin"): lambda r: _length(0.125 * r.foot_length),
    ("step_adjustment", "max_offset"): lambda r: (_length(r.leg_length / 9.0),) * 2,
    ("step_adjustment", "reach"): lambda r: (
        _length(r.leg_length / 3.0),
        _length(4.0 * r.leg_length / 9.0),
        _length(r.leg_length / 3.0),
    ),
    ("step_adjustment", "min_foot_separation"): lambda r: _length(0.9 * r.hip_spacing),
    ("simulation", "fall_com_error"): lambda r: _length(0.5 * r.com_height),
}
_ROBOT_DEFAULT_SECTIONS = ("gait", "robot", "controller", "step_adjustment", "simulation")

_SECTIONS = {
    "gait": Gait,
    "robot": Robot,
    "controller": Controller,
    "noise": Noise,
    "step_adjustment": StepAdjustment,
    "simulation": Simulation,
}
_TOP_KEYS = {"description", "pushes", "footsteps", *_SECTIONS}
# Gait fields that generate the steps: an explicit footstep list replaces them
_GENERATING_FIELDS = ("steps", "step_length", "step_lateral", "turn")


def _describe(meta: dict[str, Any], kind: str) -> str:
    if "choices" in meta:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("lo", -INF), meta.get("hi", INF)
    left = "(" if meta.get("lo_open") else "["
    rng = f"{left}{lo:g}, {hi:g}]" if hi < INF else f"{left}{lo:g}, inf)"
    if kind == "int":
        return f"an integer in {rng}"
    if kind.startswith("tuple"):
        return f"a list of {meta['length']} finite numbers, each in {rng}"
    return f"a finite number in {rng}"


def _number(value: Any, meta: dict[str, Any], where: str, path: str, kind: str) -> float:
    ok_type = isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "int":
        ok_type = isinstance(value, int) and not isinstance(value, bool)
    if not ok_type or not math.isfinite(value):
        raise ScenarioError(where, path, f"must be {_describe(meta, kind)}, got {value!r}")
    lo, hi = meta.get("lo", -INF), meta.get("hi", INF)
    bad_lo = value <= lo if meta.get("lo_open") else value < lo
    if bad_lo or value > hi:
        raise ScenarioError(where, path, f"must be {_describe(meta, kind)}, got {value!r}")
    return int(value) if kind == "int" else float(value)


def _value(value: Any, typ: Any, meta: dict[str, Any], where: str, path: str) -> Any:
    if typ is bool:
        if not isinstance(value, bool):
            raise ScenarioError(where, path, f"must be true or false, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ScenarioError(where, path, f"must be a string, got {value!r}")
        if "choices" in meta and value not in meta["choices"]:
            raise ScenarioError(where, path, f"must be {_describe(meta, 'str')}, got {value!r}")
        return value
    if typ is int:
        return _number(value, meta, where, path, "int")
    if typ is float:
        return _number(value, meta, where, path, "float")
    if typing.get_origin(typ) is tuple:
        n = meta["length"]
        if not isinstance(value, list | tuple) or len(value) != n:
            raise ScenarioError(where, path, f"must be {_describe(meta, 'tuple')}, got {value!r}")
        return tuple(_number(v, meta, where, f"{path}[{i}]", "float") for i, v in enumerate(value))
    raise AssertionError(f"unhandled field type {typ}")


def _build(cls: type, raw: Any, where: str, prefix: str) -> Any:
    if not isinstance(raw, dict):
        raise ScenarioError(where, prefix, f"must be a table, got {raw!r}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    for key in raw:
        if key not in known:
            allowed = ", ".join(sorted(known))
            raise ScenarioError(where, f"{prefix}.{key}", f"unknown key; allowed: {allowed}")
    kwargs = {}
    for name, value in raw.items():
        kwargs[name] = _value(value, hints[name], known[name].metadata, where, f"{prefix}.{name}")
    return cls(**kwargs)


def _check(s: Scenario, where: str) -> None:
    """Refuse a scenario whose fields do not fit together, or whose gait the robot cannot walk
    (``walker.feasibility``), naming the first field to change."""
    from walker.feasibility import (
        check_adjustment_reach,
        check_landing_speed,
        check_steps,
    )

    robot = s.robot_model
    _check_periods(s, where)
    check_landing_speed(s.step_adjustment.max_landing_speed, s.controller.control_dt, where)
    if s.step_adjustment.timing:
        _check_timing(s, where)
        check_adjustment_reach(s.step_adjustment, robot, where)
    if s.footsteps and s.gait.steps != len(s.footsteps):  # a Scenario built in code, not TOML
        raise ScenarioError(
            where, "gait.steps", f"must be the number of footsteps listed ({len(s.footsteps)})"
        )
    check_steps(s, robot, where)
    _check_pushes(s, robot, where)


def _check_periods(s: Scenario, where: str) -> None:
    """The durations: double support within the step, touch-down and momentum windows ordered,
    every period a whole number of the next shorter one."""
    g, c, sim = s.gait, s.controller, s.simulation

    def multiple(value: float, of: float) -> bool:
        n = round(value / of)
        return n >= 1 and abs(n * of - value) < 1e-9

    if g.double_support_duration >= g.step_duration:
        raise ScenarioError(
            where,
            "gait.double_support_duration",
            f"must be less than gait.step_duration ({g.step_duration:g} s)",
        )
    if c.touchdown_on_time >= c.touchdown_window and c.touchdown_force > 0:
        raise ScenarioError(
            where,
            "controller.touchdown_on_time",
            f"must be less than controller.touchdown_window ({c.touchdown_window:g} s), or no "
            f"touch-down is ever detected (set controller.touchdown_force = 0 for that), got "
            f"{c.touchdown_on_time:g} s",
        )
    if c.momentum_fade[0] >= c.momentum_fade[1]:
        raise ScenarioError(
            where,
            "controller.momentum_fade",
            f"must be [start, end] with start < end [m], got {list(c.momentum_fade)}",
        )
    if not multiple(c.control_dt, sim.dt):
        raise ScenarioError(
            where,
            "controller.control_dt",
            f"must be a whole multiple of simulation.dt ({sim.dt:g} s)",
        )
    if not multiple(g.step_duration, c.control_dt):
        raise ScenarioError(
            where,
            "gait.step_duration",
            f"must be a whole multiple of controller.control_dt ({c.control_dt:g} s)",
        )
    if g.double_support_duration > 0 and not multiple(g.double_support_duration, c.control_dt):
        raise ScenarioError(
            where,
            "gait.double_support_duration",
            f"must be 0 or a whole multiple of controller.control_dt ({c.control_dt:g} s)",
        )


def _check_timing(s: Scenario, where: str) -> None:
    """Step timing adaptation: on the adjusted step, with a swing time range about the single
    support's."""
    sa = s.step_adjustment
    if not sa.enabled:
        raise ScenarioError(
            where,
            "step_adjustment.timing",
            "requires step_adjustment.enabled = true (timing adapts the adjusted step)",
        )
    ssd = s.gait.single_support_duration
    if sa.min_swing_time > ssd + 1e-9:
        raise ScenarioError(
            where,
            "step_adjustment.min_swing_time",
            f"must be at most the single support duration (gait.step_duration - "
            f"gait.double_support_duration = {ssd:g} s), got {sa.min_swing_time:g}",
        )
    if sa.max_swing_time < ssd - 1e-9:
        raise ScenarioError(
            where,
            "step_adjustment.max_swing_time",
            f"must be at least the single support duration (gait.step_duration - "
            f"gait.double_support_duration = {ssd:g} s), got {sa.max_swing_time:g}",
        )


def _check_pushes(s: Scenario, robot: RobotModel, where: str) -> None:
    """Each push within the run, on the COM or a body of the robot, at least a physics step."""
    dt = s.simulation.dt
    for i, p in enumerate(s.pushes):
        if p.time + p.duration > s.total_time:
            raise ScenarioError(
                where, f"pushes.{i}.time", f"push must end within the run (0 to {s.total_time:g} s)"
            )
        bodies = robot.body_names
        if p.point != "com" and p.point not in bodies:
            raise ScenarioError(
                where,
                f"pushes.{i}.point",
                f"must be 'com' or a body of {Path(robot.pinocchio_path).name} "
                f"({', '.join(bodies)}), got {p.point!r}",
            )
        if p.duration < dt:
            raise ScenarioError(
                where, f"pushes.{i}.duration", f"must be at least simulation.dt ({dt:g} s)"
            )


def _footsteps(raw: dict[str, Any], where: str) -> tuple[Footstep, ...]:
    """The ``[[footsteps]]`` tables: each needs x and y; they replace the generated steps."""
    listed = raw["footsteps"]
    if not isinstance(listed, list):
        raise ScenarioError(where, "footsteps", "must be an array of tables ([[footsteps]])")
    if not 1 <= len(listed) <= MAX_STEPS:
        raise ScenarioError(
            where, "footsteps", f"must list 1 to {MAX_STEPS} footsteps, got {len(listed)}"
        )
    steps = []
    for i, table in enumerate(listed):
        if isinstance(table, dict):
            for key in _FOOTSTEP_REQUIRED:
                if key not in table:
                    raise ScenarioError(
                        where,
                        f"footsteps.{i}.{key}",
                        "missing: each footstep needs x and y [m] (sole centre, world frame); "
                        "yaw [deg] defaults to 0",
                    )
        steps.append(_build(Footstep, table, where, f"footsteps.{i}"))
    gait = raw.get("gait")
    if isinstance(gait, dict):
        for key in _GENERATING_FIELDS:
            if key in gait:
                raise ScenarioError(
                    where,
                    f"gait.{key}",
                    f"must not be given with [[footsteps]]: the {len(listed)} footsteps listed "
                    f"are the steps (remove gait.{key} or the list)",
                )
    return tuple(steps)


def _robot_section(raw: dict[str, Any], where: str, base_dir: Path | None) -> Robot:
    """The ``[robot]`` table with its model resolved (a bundled name as it is, a file as an
    absolute path from ``base_dir``), the model read: a robot walker cannot use is refused
    here, naming ``robot.model`` and what is wrong with the file."""
    robot = _build(Robot, raw.get("robot", {}), where, "robot")
    try:
        if robot.model not in bundled_robots():
            robot = replace(robot, model=str(resolve_robot_path(robot.model, base_dir)))
        load_robot_model(robot.model, *robot.foot_bodies)
    except ModelError as exc:
        field = "robot.model"
        text = str(exc)
        for side in ("left", "right"):
            if f"robot.{side}_foot:" in text:
                field = f"robot.{side}_foot"
        raise ScenarioError(where, field, text) from None
    return robot


def scenario_from_dict(
    raw: dict[str, Any], where: str, name: str, base_dir: Path | None = None
) -> Scenario:
    """Validate a raw TOML table into a Scenario (``where`` names the file in errors; a relative
    ``robot.model`` starts from ``base_dir``, else from the current directory)."""
    for key in raw:
        if key not in _TOP_KEYS:
            raise ScenarioError(where, key, "unknown key; allowed: " + ", ".join(sorted(_TOP_KEYS)))
    kwargs: dict[str, Any] = {"name": name, "source": where}
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(where, "description", f"must be a string, got {desc!r}")
    kwargs["description"] = desc
    for sec, cls in _SECTIONS.items():
        if sec in raw and sec != "robot":
            kwargs[sec] = _build(cls, raw[sec], where, sec)
    kwargs["robot"] = _robot_section(raw, where, base_dir)
    pushes = raw.get("pushes", [])
    if not isinstance(pushes, list):
        raise ScenarioError(where, "pushes", "must be an array of tables ([[pushes]])")
    kwargs["pushes"] = tuple(_build(Push, p, where, f"pushes.{i}") for i, p in enumerate(pushes))
    if "footsteps" in raw:
        kwargs["footsteps"] = _footsteps(raw, where)
        kwargs["gait"] = replace(kwargs.get("gait", Gait()), steps=len(kwargs["footsteps"]))
    s = Scenario(**kwargs)
    _check(s, where)
    return s


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario names and their files."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    bundled = bundled_scenarios()
    if str(name_or_path) in bundled:
        return bundled[str(name_or_path)]
    if p.suffix == ".toml" or p.exists() or "/" in str(name_or_path):
        return p
    names = ", ".join(bundled)
    raise ScenarioError(
        str(name_or_path), "scenario", f"not a bundled scenario ({names}) nor a file"
    )


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with a dotted key and a TOML value (a bare word is taken as a string)."""
    if "=" not in text:
        raise ScenarioError("--set", text, "expected KEY=VALUE, e.g. gait.steps=4")
    key, value = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ScenarioError("--set", text, "empty key")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def _apply_override(raw: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node: Any = raw
    for i, part in enumerate(parts[:-1]):
        here = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) > len(node):
                raise ScenarioError(
                    "--set", here, f"no such entry: use an index from 0 to {len(node)} (a new one)"
                )
            if int(part) == len(node):
                node.append({})  # a new entry with default values, e.g. a push
            node = node[int(part)]
        elif isinstance(node, dict):
            if part not in node:
                node[part] = [] if (i == 0 and part in ("pushes", "footsteps")) else {}
            node = node[part]
        else:
            raise ScenarioError("--set", here, "is not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) > len(node):
            raise ScenarioError("--set", key, f"no such entry (there are {len(node)})")
        if int(last) == len(node):
            node.append(value)
        else:
            node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError("--set", key, "is not a table")


def _read(path: Path) -> dict[str, Any]:
    where = str(path)
    if path.is_dir():
        raise ScenarioError(where, "file", "is a directory, expected a scenario .toml file")
    if not path.exists():
        raise ScenarioError(where, "file", "does not exist")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            where, "file", f"is not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    except OSError as exc:
        raise ScenarioError(where, "file", f"cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(where, "file", f"is not valid TOML: {exc}") from None


def load_scenario(
    name_or_path: str | Path = "ten_steps", overrides: list[str] | dict[str, Any] | None = None
) -> Scenario:
    """Load a bundled scenario by name, or a TOML file by path, and apply ``--set`` overrides.

    Args:
        name_or_path: a bundled name (see ``walker list``) or a path to a .toml file.
        overrides: ``["gait.steps=4", ...]`` or ``{"gait.steps": 4}``.
    """
    path, raw, where = _raw_with_overrides(name_or_path, overrides)
    return scenario_from_dict(raw, where, path.stem, path.parent)


def load_robot(
    name_or_path: str | Path = "ten_steps", overrides: list[str] | dict[str, Any] | None = None
) -> RobotModel:
    """The robot model of a scenario (with ``--set`` overrides), without checking the rest of
    the scenario against it: what ``walker model`` reports on.

    Raises:
        ScenarioError: naming ``robot.model`` (or the foot fields) and what is wrong.
    """
    path, raw, where = _raw_with_overrides(name_or_path, overrides)
    robot = _robot_section(raw, where, path.parent)
    return load_robot_model(robot.model, *robot.foot_bodies)


def _raw_with_overrides(
    name_or_path: str | Path, overrides: list[str] | dict[str, Any] | None
) -> tuple[Path, dict[str, Any], str]:
    """The scenario file, its raw table with the overrides applied, and how errors name it."""
    path = _resolve(name_or_path)
    raw = _read(path)
    items = (
        overrides.items()
        if isinstance(overrides, dict)
        else [parse_override(o) for o in overrides or []]
    )
    for key, value in items:
        if key == "robot.model" and isinstance(value, str):
            value = _from_here(value)  # a path on the command line starts where it is typed
        _apply_override(raw, key, value)
    where = str(path) + (" (with --set overrides)" if overrides else "")
    return path, raw, where


def _from_here(model: str) -> str:
    """A ``robot.model`` override: a bundled robot's name as it is, a path made absolute from
    the current directory."""
    if model in bundled_robots():
        return model
    return str(Path(model).expanduser().resolve())


def scenario_to_dict(s: Any) -> Any:
    """A plain, JSON-ready view of a scenario (for summaries)."""
    if is_dataclass(s):
        return {f.name: scenario_to_dict(getattr(s, f.name)) for f in fields(s)}
    if isinstance(s, tuple):
        return [scenario_to_dict(v) for v in s]
    return s

"""Scenarios: TOML files parsed into frozen dataclasses, every field checked.

A bad file or override raises ScenarioError naming the file, the field and what is allowed.
"""

from __future__ import annotations

import functools
import math
import tomllib
import typing
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from walker.errors import ScenarioError
from walker.paths import MODEL_DIR, SCENARIO_DIR

__all__ = [
    "Gait",
    "Robot",
    "Controller",
    "Noise",
    "Push",
    "StepAdjustment",
    "Simulation",
    "Scenario",
    "load_scenario",
    "bundled_scenarios",
    "parse_override",
    "MAX_STEP_LENGTH",
    "MAX_STEPS",
]

MAX_STEP_LENGTH = 0.3  # [m] per step along the path: the swing foot then travels 0.6 m
MAX_STEPS = 1000
INF = math.inf
ROBOT_MODEL_PATH = MODEL_DIR / "biped" / "biped.xml"  # the bodies a push may name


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
        0.2, -MAX_STEP_LENGTH, MAX_STEP_LENGTH, doc="SL: forward advance per step [m]"
    )
    step_lateral: float = _f(0.0, -0.15, 0.15, doc="sideways advance per step [m]")
    step_width: float = _f(0.1, 0.0, 0.3, lo_open=True, doc="SW: lateral distance between feet [m]")
    step_duration: float = _f(1.0, 0.2, 5.0, doc="SD = SSD + DSD [s]")
    double_support_duration: float = _f(0.0, 0.0, 5.0, doc="DSD [s]")
    swing_height: float = _f(0.05, 0.0, 0.15, doc="swing-foot apex [m]")
    first_swing: str = _f("auto", choices=("auto", "left", "right"), doc="first foot to swing")

    @property
    def single_support_duration(self) -> float:
        return self.step_duration - self.double_support_duration


@dataclass(frozen=True)
class Robot:
    """The real robot (what the simulation does)."""

    mass: float = _f(30.0, 0.0, 1000.0, lo_open=True, doc="total mass [kg]")
    com_height: float = _f(
        1.0,
        0.0,
        3.0,
        lo_open=True,
        doc="true COM height (lipm; mujoco adds a head payload to reach it) [m]",
    )
    foot_length: float = _f(0.2, 0.0, 0.5, lo_open=True, doc="sole length [m]")
    foot_width: float = _f(0.095, 0.0, 0.3, lo_open=True, doc="sole width [m]")


@dataclass(frozen=True)
class Controller:
    """What planner, estimator and controller assume, and their gains."""

    com_height: float = _f(1.0, 0.0, 3.0, lo_open=True, doc="assumed COM height [m]")
    control_dt: float = _f(0.005, 0.0005, 0.05, doc="control period [s]")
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
        0.02, 0.0, 0.04, doc="keep the desired ZMP this far inside the soles [m]"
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
class StepAdjustment:
    """Online footstep adjustment (eq. 11 + compliance margin and slope)."""

    enabled: bool = _f(False, doc="adjust the next landing point")
    margin: float = _f(0.025, 0.0, 1.0, doc="compliance margin [m]")
    slope: float = _f(1.2, 0.0, 10.0, doc="offset per metre of DCM error beyond the margin")
    max_offset: tuple[float, float] = _f(
        (0.1, 0.1), 0.0, 1.0, length=2, doc="reach limit x, y [m]: a 0.2 m step grows to 0.3 m"
    )
    lock_time: float = _f(0.1, 0.0, 5.0, doc="no changes this close to touch-down [s]")
    min_foot_separation: float = _f(0.09, 0.0, 1.0, doc="min lateral gap of foot centres [m]")
    prediction: str = _f(
        "ankle",
        choices=("support", "ankle"),
        doc="end-of-step error: eq. 11 with the ZMP on the stance foot, or what the ankle cannot absorb",
    )


@dataclass(frozen=True)
class Simulation:
    """Simulation settings."""

    dt: float = _f(0.001, 1e-5, 0.01, doc="physics step [s]")
    settle_time: float = _f(3.0, 0.0, 60.0, doc="standing time after the last step [s]")
    seed: int = _f(0, 0, 2**63 - 1, doc="random seed")
    fall_com_error: float = _f(
        0.5,
        0.0,
        10.0,
        lo_open=True,
        doc="lipm: fall when the COM is this far off its reference [m]",
    )


@dataclass(frozen=True)
class Scenario:
    """One experiment."""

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

    @property
    def walk_time(self) -> float:
        """Initial stand, N steps, final stand [s]."""
        return (self.gait.steps + 2) * self.gait.step_duration

    @property
    def total_time(self) -> float:
        return self.walk_time + self.simulation.settle_time

    def with_seed(self, seed: int) -> Scenario:
        return replace(self, simulation=replace(self.simulation, seed=seed))


_SECTIONS = {
    "gait": Gait,
    "robot": Robot,
    "controller": Controller,
    "noise": Noise,
    "step_adjustment": StepAdjustment,
    "simulation": Simulation,
}
_TOP_KEYS = {"description", "pushes", *_SECTIONS}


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


@functools.cache
def _robot_body_names(model_path: Path = ROBOT_MODEL_PATH) -> tuple[str, ...]:
    """Named bodies of the robot MJCF (read with xml.etree: no simulator needed to validate)."""
    try:
        root = ET.parse(model_path).getroot()
    except (OSError, ET.ParseError):
        return ()  # the model's own checks report an unreadable file; do not mask them here
    return tuple(b.get("name", "") for b in root.iter("body") if b.get("name"))


def _check(s: Scenario, where: str) -> None:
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
    if math.hypot(g.step_length, g.step_lateral) > MAX_STEP_LENGTH:
        raise ScenarioError(
            where,
            "gait.step_length",
            f"step vector longer than the leg's reach ({MAX_STEP_LENGTH} m per step)",
        )
    if g.step_width < s.robot.foot_width:
        raise ScenarioError(
            where,
            "gait.step_width",
            f"must be at least robot.foot_width ({s.robot.foot_width:g} m) or the feet overlap",
        )
    for i, p in enumerate(s.pushes):
        if p.time + p.duration > s.total_time:
            raise ScenarioError(
                where, f"pushes.{i}.time", f"push must end within the run (0 to {s.total_time:g} s)"
            )
        bodies = _robot_body_names()
        if p.point != "com" and bodies and p.point not in bodies:
            raise ScenarioError(
                where,
                f"pushes.{i}.point",
                f"must be 'com' or a body of {ROBOT_MODEL_PATH.name} ({', '.join(bodies)}), "
                f"got {p.point!r}",
            )
        if p.duration < sim.dt:
            raise ScenarioError(
                where, f"pushes.{i}.duration", f"must be at least simulation.dt ({sim.dt:g} s)"
            )


def scenario_from_dict(raw: dict[str, Any], where: str, name: str) -> Scenario:
    """Validate a raw TOML table into a Scenario (``where`` names the file in errors)."""
    for key in raw:
        if key not in _TOP_KEYS:
            raise ScenarioError(where, key, "unknown key; allowed: " + ", ".join(sorted(_TOP_KEYS)))
    kwargs: dict[str, Any] = {"name": name, "source": where}
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(where, "description", f"must be a string, got {desc!r}")
    kwargs["description"] = desc
    for sec, cls in _SECTIONS.items():
        if sec in raw:
            kwargs[sec] = _build(cls, raw[sec], where, sec)
    pushes = raw.get("pushes", [])
    if not isinstance(pushes, list):
        raise ScenarioError(where, "pushes", "must be an array of tables ([[pushes]])")
    kwargs["pushes"] = tuple(_build(Push, p, where, f"pushes.{i}") for i, p in enumerate(pushes))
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
                node[part] = [] if (i == 0 and part == "pushes") else {}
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
    path = _resolve(name_or_path)
    raw = _read(path)
    items = (
        overrides.items()
        if isinstance(overrides, dict)
        else [parse_override(o) for o in overrides or []]
    )
    for key, value in items:
        _apply_override(raw, key, value)
    where = str(path) + (" (with --set overrides)" if overrides else "")
    return scenario_from_dict(raw, where, path.stem)


def scenario_to_dict(s: Any) -> Any:
    """A plain, JSON-ready view of a scenario (for summaries)."""
    if is_dataclass(s):
        return {f.name: scenario_to_dict(getattr(s, f.name)) for f in fields(s)}
    if isinstance(s, tuple):
        return [scenario_to_dict(v) for v in s]
    return s

"""Malformed scenarios and ``--set`` overrides, generated: every one exits 2 with one line.

Each case goes through the real CLI entry (``walker.cli.main``, in-process) with the reduced
backend. The simulation itself is replaced by a function that fails the test: bad input must be
refused before anything runs. A few cases also go through a real subprocess.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import string
import subprocess
import sys
import tempfile
import typing
from dataclasses import dataclass, fields, replace
from pathlib import Path
from unittest import mock

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robot_variants import Variant, write_variant

from walker.cli import main
from walker.feasibility import hip_yaw_limit, leg_geometry
from walker.robot_model import load_robot_model
from walker.scenario import _SECTIONS, MAX_STEPS, Footstep, load_scenario

pytestmark = pytest.mark.xdist_group("test_bad_input_properties")  # its module fixtures once

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BASE_SCENARIO = "ten_steps"
WALKER = [sys.executable, "-m", "walker.cli"]
ROBOT = load_robot_model()  # the base scenario's
ROBOT_FILE = Path(ROBOT.pinocchio_path)  # its robot MJCF


@dataclass(frozen=True)
class BadInput:
    """One malformed input: what to write or pass, and the field the message must name."""

    field: str  # the message must contain "field '<field>"
    toml: str | None = None  # file contents (None: use the bundled BASE_SCENARIO)
    raw: bytes | None = None  # file bytes, for non-UTF-8 input
    sets: tuple[str, ...] = ()
    directory: bool = False  # pass a directory where the scenario file should be
    missing: bool = False  # pass a path that does not exist
    robot_model: Path | None = None  # check gaits against this robot MJCF (robot.model)


def _toml(value: object) -> str:
    """A TOML literal for ``value`` (nan and inf included)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON escapes are TOML basic-string escapes
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def _field_specs() -> list[tuple[str, str, typing.Any, dict]]:
    """(section, key, type, metadata) of every scenario field with a range, type or choice."""
    specs = []
    for section, cls in _SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for f in fields(cls):
            specs.append((section, f.name, hints[f.name], dict(f.metadata)))
    return specs


FIELD_SPECS = _field_specs()


def _floats(*args, **kwargs):
    """st.floats without subnormals: a library loaded by another test may flush them to zero."""
    return st.floats(*args, allow_subnormal=False, **kwargs)


NOT_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
# printable ASCII only: what every TOML string literal below can hold unescaped
TEXT = st.text(alphabet=string.ascii_letters + string.digits + " -_.", max_size=8)
NOT_A_NUMBER = st.one_of(TEXT, st.booleans(), st.lists(st.integers(), max_size=2), NOT_FINITE)


@st.composite
def _bad_value(draw: st.DrawFn, typ: typing.Any, meta: dict) -> object:
    """A value the field must refuse: wrong type, not finite, or outside its range."""
    if typ is bool:
        return draw(st.one_of(st.integers(), TEXT, _floats(allow_nan=False)))
    if typ is str:
        if "choices" not in meta:  # a free string (push point handled separately)
            return draw(st.one_of(st.integers(), st.booleans(), st.lists(st.integers())))
        bad_text = TEXT.filter(lambda t: t not in meta["choices"])
        return draw(st.one_of(bad_text, st.integers(), st.booleans()))
    if typing.get_origin(typ) is tuple:
        n = meta["length"]
        wrong_length = st.lists(_floats(0, 1), max_size=6).filter(lambda v: len(v) != n)
        with_bad_item = st.lists(NOT_FINITE, min_size=n, max_size=n)
        return draw(st.one_of(wrong_length, with_bad_item, TEXT, st.integers()))
    lo, hi = meta.get("lo", -math.inf), meta.get("hi", math.inf)
    options = [NOT_A_NUMBER]
    if hi < math.inf:  # above the range (a float bound: seeds reach 2**63 - 1)
        above = _floats(min_value=float(hi), allow_infinity=False)
        options.append(above.filter(lambda x: x > hi))
    if lo > -math.inf:  # below it, or on an open lower bound (and not -0.0 for a bound of 0)
        lo_open = meta.get("lo_open", False)
        below = _floats(max_value=float(lo), allow_nan=False, allow_infinity=False)
        options.append(below.filter(lambda x: x < lo or (lo_open and x == lo)))
    if typ is int:
        options.append(_floats(allow_nan=False))  # any float: a count is written as an integer
    value = draw(st.one_of(options))
    if typ is int and isinstance(value, float) and math.isfinite(value) and int(value) > hi:
        # huge counts, as ints too (only when truncation keeps them out of range: 50.5 -> 50 is in)
        value = draw(st.sampled_from([value, int(value)]))
    return value


@st.composite
def bad_field_values(draw: st.DrawFn) -> BadInput:
    """A wrong type, NaN/inf or out-of-range value, in the file or through ``--set``."""
    section, key, typ, meta = draw(st.sampled_from(FIELD_SPECS))
    value = draw(_bad_value(typ, meta))
    field = f"{section}.{key}"
    if draw(st.booleans()):
        return BadInput(field, sets=(f"{field}={_toml(value)}",))
    return BadInput(field, toml=f"[{section}]\n{key} = {_toml(value)}\n")


IDENTIFIER = st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True)


@st.composite
def unknown_keys_and_tables(draw: st.DrawFn) -> BadInput:
    """Unknown keys and extra tables, top level or inside a section."""
    section = draw(st.sampled_from(sorted(_SECTIONS)))
    known = {f.name for f in fields(_SECTIONS[section])}
    key = draw(IDENTIFIER.filter(lambda k: k not in known))
    top = draw(
        IDENTIFIER.filter(lambda k: k not in {*_SECTIONS, "description", "pushes", "footsteps"})
    )
    kind = draw(st.sampled_from(["key", "subtable", "top_table", "top_key", "set"]))
    if kind == "key":
        return BadInput(f"{section}.{key}", toml=f"[{section}]\n{key} = 1\n")
    if kind == "subtable":
        return BadInput(f"{section}.{key}", toml=f"[{section}.{key}]\nx = 1\n")
    if kind == "top_table":
        return BadInput(top, toml=f"[{top}]\nx = 1\n")
    if kind == "top_key":
        return BadInput(top, toml=f'{top} = "x"\n')
    return BadInput(f"{section}.{key}", sets=(f"{section}.{key}=1",))


@st.composite
def wrong_shapes(draw: st.DrawFn) -> BadInput:
    """A section that is not a table, pushes that are not an array of tables, missing entries."""
    section = draw(st.sampled_from(sorted(_SECTIONS)))
    scalar = _toml(draw(st.one_of(st.integers(), TEXT, st.booleans())))
    cases = [
        BadInput(section, toml=f"{section} = {scalar}\n"),
        BadInput(section, toml=f"[[{section}]]\nx = 1\n"),  # an array of tables, not a table
        BadInput("pushes", toml=f"pushes = {scalar}\n"),
        BadInput("pushes", toml="[pushes]\ntime = 1.0\n"),  # a table, not [[pushes]]
        BadInput("pushes.0", sets=(f"pushes.0={scalar}",)),
        BadInput("pushes.3", sets=("pushes.3.time=1.0",)),  # ten_steps has no push 0, 1, 2
        BadInput(
            f"{section}.x.y", sets=(f"{section}.steps.y=1", f"{section}.x=1", f"{section}.x.y=1")
        ),
    ]
    case = draw(st.sampled_from(cases))
    if case.field.endswith(".x.y"):  # "gait.steps.y" in gait, else the unknown "x": see below
        return BadInput(f"{section}.x.y", sets=(f"{section}.x=1", f"{section}.x.y=1"))
    return case


@st.composite
def bad_pushes(draw: st.DrawFn) -> BadInput:
    """A push after the run, a push at a body the robot lacks, a push shorter than a tick."""
    total_time = load_scenario(BASE_SCENARIO).total_time
    kind = draw(st.sampled_from(["late", "body", "duration"]))
    if kind == "late":
        start = draw(_floats(total_time, 1e9))
        return BadInput("pushes.0.time", sets=(f"pushes.0.time={start!r}",))
    if kind == "body":
        body = draw(IDENTIFIER.filter(lambda b: b not in {"com", *ROBOT.body_names}))
        return BadInput("pushes.0.point", toml=f'[[pushes]]\ntime = 1.0\npoint = "{body}"\n')
    d = draw(st.one_of(_floats(max_value=0.0, allow_nan=False, allow_infinity=False), NOT_FINITE))
    return BadInput("pushes.0.duration", toml=f"[[pushes]]\ntime = 1.0\nduration = {_toml(d)}\n")


GAP_MARGIN = 1e-4  # [m] generated colliding feet overlap at least this much
FOOT_WIDTH = 0.095  # [m] robot.foot_width in the base scenario (the default)


def _gait_case(field: str, gait: dict[str, float], robot: dict[str, float], use_file: bool):
    """The gait (and robot) keys as ``--set`` overrides of the base scenario, or as a file."""
    if not use_file:
        items = [("gait", gait), ("robot", robot)]
        return BadInput(
            field, sets=tuple(f"{t}.{k}={v!r}" for t, kv in items for k, v in kv.items())
        )
    text = "[gait]\n" + "".join(f"{k} = {v!r}\n" for k, v in gait.items())
    if robot:
        text += "[robot]\n" + "".join(f"{k} = {v!r}\n" for k, v in robot.items())
    return BadInput(field, toml=text)


@st.composite
def colliding_gaits(draw: st.DrawFn) -> BadInput:
    """Soles closer sideways than a sole width: step_width - |step_lateral| < robot.foot_width."""
    foot_width = draw(_floats(0.05, 0.15))
    lateral = draw(st.sampled_from([0.0, 1.0])) * draw(_floats(0.001, 0.15))
    lateral *= draw(st.sampled_from([-1.0, 1.0]))
    width = draw(_floats(0.001, min(foot_width + abs(lateral) - GAP_MARGIN, 0.3)))
    field = "gait.step_lateral" if lateral else "gait.step_width"
    gait = {"step_width": width, "step_lateral": lateral}
    return _gait_case(field, gait, {"foot_width": foot_width}, draw(st.booleans()))


# The base scenario's robot at half its size (every length halved, the masses kept): it stands as
# the original does at home, knees bent as much, so its steps reach half as far, |step_length| <=
# 0.24 m at most (0.48 m on the original)
VARIANT = Variant(scale=0.5, mass=8.0)  # mass x M S^3 = 1
VARIANT_STEP_LENGTH = (0.25, 0.3)  # [m] out of the variant's reach, within the original's


@pytest.fixture(scope="module")
def small_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robot file at half its size (``tests/robot_variants.py``)."""
    leg = leg_geometry(ROBOT, "left")
    path = write_variant(ROBOT_FILE, tmp_path_factory.mktemp("model") / "small_robot.xml", VARIANT)
    # by hand: the shortest generated step, ignoring dy (which only adds), vs the small reach
    dz = VARIANT.scale * (leg.hip_height - leg.ankle_height)
    shortest = math.hypot(VARIANT_STEP_LENGTH[0] / 2, dz)
    assert shortest > VARIANT.scale * leg.reach
    return path


@st.composite
def unreachable_gaits(draw: st.DrawFn) -> BadInput:
    """For the small variant: gaits of the envelope with steps it cannot reach."""
    width = draw(_floats(FOOT_WIDTH, 0.2))
    room = min(0.1, width - FOOT_WIDTH)
    gait = {
        "step_length": draw(st.sampled_from([-1.0, 1.0])) * draw(_floats(*VARIANT_STEP_LENGTH)),
        "step_lateral": draw(_floats(-room, room)),
        "step_width": width,
    }
    return _gait_case("gait.step_length", gait, {}, draw(st.booleans()))


# -- turning gaits and footstep lists ---------------------------------------------------------
LIST_WIDTH = 0.15  # [m] the initial stance of the generated footstep lists
FOOTSTEP_SPECS = [(f.name, typing.get_type_hints(Footstep)[f.name], dict(f.metadata))
                  for f in fields(Footstep)]  # fmt: skip


def _footstep_file(steps: list[dict[str, object]], gait: str = "") -> str:
    text = f"[gait]\nstep_width = {LIST_WIDTH}\n{gait}"
    for step in steps:
        text += "[[footsteps]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in step.items())
    return text


FIRST = {"x": 0.1, "y": 0.075, "yaw": 0.0}  # a left step the robot can take


@st.composite
def bad_footstep_values(draw: st.DrawFn) -> BadInput:
    """A footstep field of the wrong type, not finite or out of range, or x or y left out."""
    index = draw(st.integers(0, 2))
    steps = [dict(FIRST), {"x": 0.2, "y": -0.075, "yaw": 0.0}, {"x": 0.3, "y": 0.075}][: index + 1]
    key, typ, meta = draw(st.sampled_from(FOOTSTEP_SPECS))
    if key in ("x", "y") and draw(st.booleans()):
        del steps[index][key]
    else:
        steps[index][key] = draw(_bad_value(typ, meta))
    return BadInput(f"footsteps.{index}.{key}", toml=_footstep_file(steps))


@st.composite
def footsteps_with_generated_steps(draw: st.DrawFn) -> BadInput:
    """A footstep list and a gait field that generates steps (valid on its own): both given."""
    key, value = draw(st.sampled_from([
        ("steps", st.integers(1, 20)), ("step_length", _floats(-0.3, 0.3)),
        ("step_lateral", _floats(-0.15, 0.15)), ("turn", _floats(-30.0, 30.0)),
    ]))  # fmt: skip
    given = draw(value)
    if draw(st.booleans()):
        return BadInput(f"gait.{key}", toml=_footstep_file([FIRST], f"{key} = {_toml(given)}\n"))
    # the base scenario gives gait.steps; a list set on the command line meets it
    sets = tuple(f"footsteps.0.{k}={_toml(v)}" for k, v in FIRST.items())
    return BadInput("gait.steps", sets=sets)


@st.composite
def footsteps_the_robot_cannot_take(draw: st.DrawFn) -> BadInput:
    """Beyond the leg's reach, through the other foot, or turned beyond the hips' yaw range."""
    kind = draw(st.sampled_from(["far_ahead", "far_aside", "crossing", "heading"]))
    yaw = draw(_floats(-15.0, 15.0))
    if kind == "far_ahead":  # the left foot 0.5 m or more ahead: dx >= 0.25 m from the pelvis
        step = {"x": draw(_floats(0.5, 5.0)) * draw(st.sampled_from([-1.0, 1.0])), "y": 0.075}
        return BadInput("footsteps.0.x", toml=_footstep_file([{**step, "yaw": yaw}]))
    if kind == "far_aside":  # 0.6 m or more from the right foot sideways
        step = {"x": draw(_floats(-0.05, 0.05)), "y": draw(_floats(0.6, 5.0)), "yaw": yaw}
        return BadInput("footsteps.0.y", toml=_footstep_file([step]))
    if kind == "crossing":  # the right foot lands left of the left one
        step = {"x": draw(_floats(0.0, 0.3)), "y": draw(_floats(0.08, 0.4)), "yaw": yaw}
        return BadInput("footsteps.1.y", toml=_footstep_file([FIRST, step]))
    limit = math.degrees(hip_yaw_limit(ROBOT) or 0.0)  # 34.4 deg
    turn = draw(_floats(limit + 0.1, 179.0)) * draw(st.sampled_from([-1.0, 1.0]))
    second = {"x": 0.2, "y": -0.075, "yaw": yaw + turn}
    return BadInput("footsteps.1.yaw", toml=_footstep_file([{**FIRST, "yaw": yaw}, second]))


@st.composite
def turns_the_robot_cannot_make(draw: st.DrawFn) -> BadInput:
    """gait.turn beyond the hips' yaw range, or too sharp for feet 0.095-0.1 m apart."""
    sign = draw(st.sampled_from([-1.0, 1.0]))
    limit = math.degrees(hip_yaw_limit(ROBOT) or 0.0)
    if draw(st.booleans()):
        gait = {"turn": sign * draw(_floats(limit + 0.1, 90.0)), "step_width": 0.2}
    else:  # the soles 0-5 mm apart: a 10 deg turn already swings one into the other
        gait = {
            "turn": sign * draw(_floats(10.0, limit - 0.1)),
            "step_width": draw(_floats(0.095, 0.1)),
            "step_length": draw(_floats(0.0, 0.3)),
        }
    return _gait_case("gait.turn", gait, {}, draw(st.booleans()))


@st.composite
def unreadable_files(draw: st.DrawFn) -> BadInput:
    """Non-UTF-8 bytes, broken TOML, a directory, a missing file."""
    kind = draw(st.sampled_from(["bytes", "syntax", "directory", "missing"]))
    if kind == "bytes":
        head = draw(st.text(max_size=20)).encode()
        bad = draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\xe2\x28\xa1", b"\x80"]))
        return BadInput("file", raw=head + bad + draw(st.binary(max_size=20)))
    if kind == "syntax":
        return BadInput("file", toml=draw(st.sampled_from(["[gait", "x = ", "= 1", "[[a]]\n[a]"])))
    if kind == "directory":
        return BadInput("file", directory=True)
    return BadInput("file", missing=True)


@st.composite
def malformed_overrides(draw: st.DrawFn) -> BadInput:
    """``--set`` text that is not KEY=VALUE."""
    text = draw(st.text(alphabet="abc._ ", max_size=12))
    if draw(st.booleans()):
        return BadInput(text, sets=(text,))  # no '='
    return BadInput("=", sets=("=" + text,))  # empty key: the field is the text itself


@st.composite
def timing_without_step_adjustment(draw: st.DrawFn) -> BadInput:
    """step_adjustment.timing = true with step adjustment off (the default, or said so)."""
    said = draw(st.booleans())
    extra = {"enabled": False} if said else {}
    extra.update(draw(st.dictionaries(st.sampled_from(["min_swing_time", "weight_timing"]),
                                      _floats(0.1, 0.5), max_size=2)))  # fmt: skip
    table = {"timing": True, **extra}
    if draw(st.booleans()):
        return BadInput(
            "step_adjustment.timing",
            sets=tuple(f"step_adjustment.{k}={_toml(v)}" for k, v in table.items()),
        )
    body = "".join(f"{k} = {_toml(v)}\n" for k, v in table.items())
    return BadInput("step_adjustment.timing", toml=f"[step_adjustment]\n{body}")


@st.composite
def swing_times_outside_single_support(draw: st.DrawFn) -> BadInput:
    """With timing on: a shortest swing longer than single support, or a longest one shorter."""
    step = draw(st.sampled_from([0.5, 1.0, 1.5]))
    double = draw(st.sampled_from([0.0, 0.1, 0.2]))
    single = step - double
    sets = ["step_adjustment.enabled=true", "step_adjustment.timing=true",
            f"gait.step_duration={step!r}", f"gait.double_support_duration={double!r}"]  # fmt: skip
    if draw(st.booleans()):
        value = draw(_floats(single + 1e-3, 5.0))
        field = "step_adjustment.min_swing_time"
        sets += [f"{field}={value!r}", f"step_adjustment.max_swing_time={max(value, 2.0)!r}"]
    else:
        value = draw(_floats(1e-3, single - 1e-3))
        field = "step_adjustment.max_swing_time"
        sets += [f"{field}={value!r}", f"step_adjustment.min_swing_time={min(value, 0.2)!r}"]
    return BadInput(field, sets=tuple(sets))


def _run_cli(case: BadInput, tmp: Path) -> tuple[int, str, str, Path, str]:
    scenario: str = BASE_SCENARIO
    source = "--set"
    if case.toml is not None or case.raw is not None or case.directory or case.missing:
        path = tmp / "bad.toml"
        if case.raw is not None:
            path.write_bytes(case.raw)
        elif case.toml is not None:
            path.write_text(case.toml)
        elif case.directory:
            path.mkdir()
        scenario = source = str(path)
    out = tmp / "out"
    args = ["run", scenario, "--backend", "lipm", "--out", str(out)]
    for s in case.sets:
        args += ["--set", s]
    if case.robot_model is not None:
        args += ["--set", f'robot.model="{case.robot_model}"']
    stdout, stderr = io.StringIO(), io.StringIO()
    simulate = mock.patch("walker.runner.run", side_effect=AssertionError("the run started"))
    with simulate, contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = main(args)
    return rc, stdout.getvalue(), stderr.getvalue(), out, source


def _assert_refused(case: BadInput) -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        before = set(os.listdir(tmp))
        rc, stdout, stderr, out, source = _run_cli(case, tmp)
        lines = stderr.splitlines()
        assert rc == 2, (case, stderr)
        assert len(lines) == 1 and lines[0].startswith("walker: error: "), (case, stderr)
        assert source in lines[0] or "--set" in lines[0], (case, lines[0])
        assert f"field '{case.field}" in lines[0], (case, lines[0])
        assert "Traceback" not in stderr and stdout == ""
        assert not out.exists()
        left = set(os.listdir(tmp)) - before - {"bad.toml"}
        assert left == set(), left


@SETTINGS
@given(bad_field_values())
def test_a_wrong_type_nan_inf_or_out_of_range_value_exits_two_naming_the_field(case):
    _assert_refused(case)


@SETTINGS
@given(unknown_keys_and_tables())
def test_an_unknown_key_or_extra_table_exits_two_naming_it(case):
    _assert_refused(case)


@SETTINGS
@given(wrong_shapes())
def test_a_section_or_push_list_of_the_wrong_shape_exits_two_naming_it(case):
    _assert_refused(case)


@SETTINGS
@given(bad_pushes())
def test_a_late_push_an_unknown_body_or_a_too_short_push_exits_two_naming_the_field(case):
    _assert_refused(case)


@SETTINGS
@given(colliding_gaits())
def test_feet_closer_sideways_than_a_sole_width_exit_two_naming_the_field(case):
    _assert_refused(case)


@SETTINGS
@given(case=unreachable_gaits())
def test_a_step_beyond_the_models_leg_reach_exits_two_naming_step_length(case, small_model):
    _assert_refused(replace(case, robot_model=small_model))


@SETTINGS
@given(timing_without_step_adjustment())
def test_step_timing_without_step_adjustment_exits_two_naming_timing(case):
    _assert_refused(case)


@SETTINGS
@given(swing_times_outside_single_support())
def test_swing_time_bounds_that_exclude_the_nominal_swing_exit_two_naming_the_bound(case):
    _assert_refused(case)


def _reaches_the_run(sets: list[str], robot_model: Path | None, out: Path) -> bool:
    if robot_model is not None:
        sets = [*sets, f'robot.model="{robot_model}"']
    simulate = mock.patch("walker.runner.run", side_effect=KeyboardInterrupt)
    with simulate as run, contextlib.redirect_stderr(io.StringIO()):
        rc = main(["run", BASE_SCENARIO, "--backend", "lipm", "--out", str(out),
                   *(a for s in sets for a in ("--set", s))])  # fmt: skip
    return run.call_count == 1 and rc == 130


def test_the_reach_comes_from_the_model_so_the_same_step_passes_on_biped_xml(small_model, tmp_path):
    long_step = [f"gait.step_length={VARIANT_STEP_LENGTH[1]}"]
    assert _reaches_the_run(long_step, None, tmp_path / "a")
    assert _reaches_the_run(["gait.step_length=0.1"], small_model, tmp_path / "b")
    assert not _reaches_the_run(long_step, small_model, tmp_path / "c")


@SETTINGS
@given(bad_footstep_values())
def test_a_footstep_field_of_the_wrong_type_out_of_range_or_missing_exits_two_naming_it(case):
    _assert_refused(case)


@SETTINGS
@given(footsteps_with_generated_steps())
def test_a_footstep_list_with_gait_steps_exits_two_naming_the_gait_field(case):
    _assert_refused(case)


@SETTINGS
@given(footsteps_the_robot_cannot_take())
def test_a_footstep_out_of_reach_through_the_other_or_turned_too_far_exits_two_naming_it(case):
    _assert_refused(case)


@SETTINGS
@given(turns_the_robot_cannot_make())
def test_a_turn_beyond_the_hips_or_too_sharp_for_the_step_exits_two_naming_turn(case):
    _assert_refused(case)


def test_the_footstep_refusals_are_not_vacuous(tmp_path):
    """The list the refusals start from reaches the run."""
    path = tmp_path / "ok.toml"
    path.write_text(_footstep_file([FIRST, {"x": 0.2, "y": -0.075, "yaw": 10.0}]))
    simulate = mock.patch("walker.runner.run", side_effect=KeyboardInterrupt)
    with simulate as run, contextlib.redirect_stderr(io.StringIO()):
        rc = main(["run", str(path), "--backend", "lipm", "--out", str(tmp_path / "o")])
    assert run.call_count == 1 and rc == 130


@SETTINGS
@given(unreadable_files())
def test_non_utf8_broken_toml_a_directory_or_a_missing_file_exits_two_naming_the_file(case):
    _assert_refused(case)


@SETTINGS
@given(malformed_overrides())
def test_a_set_without_key_or_value_exits_two_naming_set(case):
    _assert_refused(case)


def test_huge_counts_are_refused_before_the_run():
    for text in (
        f"gait.steps={MAX_STEPS + 1}",
        "gait.steps=1e30",
        "gait.steps=10000000000000000000000",
    ):
        _assert_refused(BadInput("gait.steps", sets=(text,)))


def test_a_valid_override_reaches_the_run_so_the_refusals_above_are_not_vacuous(tmp_path):
    simulate = mock.patch("walker.runner.run", side_effect=KeyboardInterrupt)
    with simulate as run, contextlib.redirect_stderr(io.StringIO()) as err:
        rc = main(["run", BASE_SCENARIO, "--backend", "lipm", "--out", str(tmp_path / "o"),
                   "--set", "gait.steps=2", "--set", "pushes.0.time=1.0"])  # fmt: skip
    assert run.call_count == 1 and rc == 130
    assert err.getvalue() == "walker: interrupted\n"


def test_step_timing_with_step_adjustment_reaches_the_run(tmp_path):
    sets = ["step_adjustment.enabled=true", "step_adjustment.timing=true"]
    assert _reaches_the_run(sets, None, tmp_path / "a")
    assert not _reaches_the_run(sets[1:], None, tmp_path / "b")


SUBPROCESS_CASES = {
    "non_utf8.toml": (b'description = "caf\xe9"\n', "field 'file'", "not UTF-8"),
    "nan.toml": (b"[gait]\nstep_duration = nan\n", "field 'gait.step_duration'", "finite"),
    "extra.toml": (b"[gait]\nsteps = 4\n[gait.extra]\nx = 1\n", "field 'gait.extra'", "unknown"),
    "dir.toml": (None, "field 'file'", "directory"),
}


def test_bad_files_through_a_real_subprocess_exit_two_with_one_line_and_write_nothing(tmp_path):
    for name, (data, field, problem) in SUBPROCESS_CASES.items():
        path = tmp_path / name
        if data is None:
            path.mkdir()
        else:
            path.write_bytes(data)
        r = subprocess.run(
            [*WALKER, "run", str(path), "--backend", "lipm", "--out", "out"],
            cwd=tmp_path, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert r.returncode == 2, (name, r.stderr)
        line = r.stderr.strip()
        assert "\n" not in line and "Traceback" not in r.stderr, r.stderr
        assert str(path) in line and field in line and problem in line, line
        assert not (tmp_path / "out").exists()


def test_a_nan_override_through_a_real_subprocess_exits_two_and_writes_nothing(tmp_path):
    r = subprocess.run(
        [*WALKER, "run", "--backend", "lipm", "--out", "o", "--set", "pushes.0.force=[nan, 0, 0]"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "--set" in r.stderr and "field 'pushes.0.force[0]'" in r.stderr
    assert os.listdir(tmp_path) == []

"""The gait envelope: its samples and grids, its runs (lipm), and ``walker envelope`` as run by a user."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys
from unittest import mock

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.cli import main
from walker.envelope import (
    ENVELOPE,
    GAIT_FIELDS,
    MAX_DCM_RMS_M,
    MAX_LANDING_ERROR_M,
    RANGE_FIELDS,
    count_results,
    feet_collide,
    gait_overrides,
    grid_gaits,
    meets_criteria,
    narrow_envelope,
    run_envelope,
    sample_gaits,
)
from walker.errors import ScenarioError
from walker.scenario import Gait, load_scenario

pytestmark = pytest.mark.xdist_group("test_envelope")  # its module fixtures once

WALKER = [sys.executable, "-m", "walker.cli"]
TICK_S = load_scenario("ten_steps").controller.control_dt  # the biped's 5 ms control tick
FOOT_WIDTH_M = load_scenario("ten_steps").robot.foot_width  # the default robot's sole
LATTICE_TOLERANCE = 1e-9  # a value on the 0.01 lattice is within this of a multiple
BOUND_TOLERANCE = 1e-12  # floats compared with the envelope's bounds
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RESULT_FIELDS = (
    "gait", "overrides", "status", "reason", "fall_time_s", "rms_dcm_error_m",
    "max_landing_error_m", "steps_taken", "feet_collide", "walks", "meets_criteria",
)  # fmt: skip
WALKING = {
    "steps": 2,
    "step_length": 0.1,
    "step_lateral": 0.0,
    "step_width": 0.1,
    "step_duration": 1.0,
    "double_support_duration": 0.2,
    "swing_height": 0.05,
}  # a short gait the reduced model walks


def _multiple(value: float, of: float) -> bool:
    return abs(round(value / of) * of - value) < LATTICE_TOLERANCE


def _main(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as exc:  # argparse's own refusals (e.g. a non-integer)
            code = exc.code
    return code, out.getvalue(), err.getvalue()


# -- the gaits ---------------------------------------------------------------------------------
@settings(derandomize=True, max_examples=60, deadline=None)
@given(n=st.integers(0, 30), seed=st.integers(0, 2**63 - 1))
def test_samples_lie_inside_the_envelope_on_the_tick_and_length_lattices(n, seed):
    gaits = sample_gaits(n, seed)
    assert len(gaits) == n
    for g in gaits:
        assert set(g) == set(GAIT_FIELDS)
        sd, dsd = g["step_duration"], g["double_support_duration"]
        assert 0.5 - BOUND_TOLERANCE <= sd <= 2.0 + BOUND_TOLERANCE
        assert 0.0 <= dsd <= 0.4 * sd + BOUND_TOLERANCE
        assert -0.2 - BOUND_TOLERANCE <= g["step_length"] <= 0.3 + BOUND_TOLERANCE
        assert -0.1 - BOUND_TOLERANCE <= g["step_lateral"] <= 0.1 + BOUND_TOLERANCE
        assert FOOT_WIDTH_M <= g["step_width"] <= 0.2 + BOUND_TOLERANCE
        assert 0.03 - BOUND_TOLERANCE <= g["swing_height"] <= 0.12 + BOUND_TOLERANCE
        assert isinstance(g["steps"], int) and 1 <= g["steps"] <= 40
        assert abs(g["step_length"]) / sd <= 0.5 + BOUND_TOLERANCE  # the speed limit
        for name in ("step_duration", "double_support_duration"):
            assert _multiple(g[name], TICK_S) and _multiple(g[name], 0.01), (name, g[name])
        for name in ("step_length", "step_lateral", "step_width", "swing_height"):
            assert _multiple(g[name], 0.01), (name, g[name])
        assert ENVELOPE.contains(g), ENVELOPE.violations(g)


def test_the_same_seed_draws_the_same_gaits_and_another_seed_others():
    assert sample_gaits(8, 3) == sample_gaits(8, 3)
    assert sample_gaits(8, 3) != sample_gaits(8, 4)
    assert sample_gaits(3, 3) == sample_gaits(8, 3)[:3]


@st.composite
def _sub_box(draw) -> list[str]:
    """``--within`` ranges: some of the envelope's ranges, each cut to a random lattice part."""
    out = []
    for name in draw(st.sets(st.sampled_from(RANGE_FIELDS))):
        lo, hi = getattr(ENVELOPE, name)
        if name == "steps":
            a, b = sorted(draw(st.integers(lo, hi)) for _ in range(2))
        elif name == "double_support_fraction":  # wide enough for a 0.01 s DSD at any SD
            a = draw(st.sampled_from([0.0, 0.1, 0.2]))
            b = a + draw(st.sampled_from([0.05, 0.1, 0.2]))
        else:
            k_lo = math.ceil(lo / 0.01 - 1e-9)
            k_hi = math.floor(hi / 0.01 + 1e-9)
            a, b = sorted(round(draw(st.integers(k_lo, k_hi)) * 0.01, 2) for _ in range(2))
        out.append(f"{name}={a}:{b}")
    return out


@settings(derandomize=True, max_examples=80, deadline=None)
@given(ranges=_sub_box(), seed=st.integers(0, 2**63 - 1))
def test_samples_within_a_narrowed_range_stay_in_it_and_in_the_envelope(ranges, seed):
    try:
        env = narrow_envelope(ranges)
    except ScenarioError as exc:  # only a step length too fast for every step duration
        assert exc.field == "step_length" and "faster than" in exc.problem, exc
        return
    for g in sample_gaits(12, seed, env):
        assert ENVELOPE.contains(g), ENVELOPE.violations(g)
        for text in ranges:
            name, bounds = text.split("=")
            lo, hi = (float(v) for v in bounds.split(":"))
            value = (
                g["double_support_duration"] / g["step_duration"]
                if name == "double_support_fraction"
                else g[name]
            )
            assert lo - BOUND_TOLERANCE <= value <= hi + BOUND_TOLERANCE, (name, value)


def test_no_ranges_draw_exactly_the_envelope_samples():
    assert narrow_envelope([]) == ENVELOPE
    assert sample_gaits(30, 5, narrow_envelope([])) == sample_gaits(30, 5)


def test_a_fast_narrowed_step_length_draws_only_step_durations_that_allow_it():
    env = narrow_envelope(["step_length=0.28:0.3", "step_duration=0.5:0.7"])
    gaits = sample_gaits(40, 1, env)
    assert min(g["step_duration"] for g in gaits) == 0.56  # 0.28 m at 0.5 m/s
    assert all(0.28 <= g["step_length"] <= 0.3 for g in gaits)


@pytest.mark.parametrize(
    ("ranges", "field", "needle"),
    [
        (["step_duration"], "step_duration", "FIELD=LO:HI"),
        (["=0:1"], "within", "FIELD=LO:HI"),
        (["speed=0:1"], "speed", "not a range of the envelope"),
        (["steps=2:3", "steps=4:5"], "steps", "given twice"),
        (["swing_height=a:0.1"], "swing_height", "numbers"),
        (["swing_height=0.1:0.05"], "swing_height", "LO <= HI"),
        (["swing_height=0.02:0.05"], "swing_height", "leaves the envelope's 0.03:0.12"),
        (["step_width=0.105:0.109"], "step_width", "no multiple of 0.01"),
        (["steps=1.5:3"], "steps", "whole steps"),
        (["step_length=0.3:0.3", "step_duration=0.5:0.59"], "step_length", "faster than"),
    ],
)
def test_a_bad_range_is_refused_naming_within_and_the_field(ranges, field, needle):
    with pytest.raises(ScenarioError, match=needle) as exc:
        narrow_envelope(ranges)
    assert exc.value.source == "--within" and exc.value.field == field


def test_a_double_support_fraction_off_the_tick_lattice_is_refused_when_drawn():
    env = narrow_envelope(["double_support_fraction=0.3:0.3", "step_duration=0.55:0.55"])
    with pytest.raises(ScenarioError, match="double_support_fraction.*no multiple of 0.01 s"):
        sample_gaits(1, 0, env)


def test_the_command_records_the_narrowed_ranges_it_drew_from(tmp_path):
    within = ["--within", "step_duration=0.5:0.8", "--within", "double_support_fraction=0.25:0.4"]
    code, stdout, stderr = _main(
        ["envelope", "--backend", "lipm", "--grid", "0", "--samples", "2", *within]
        + ["--out", str(tmp_path)]
    )
    assert code == 0, stderr
    data = json.loads((tmp_path / "envelope.json").read_text())
    assert data["sampled_within"] == {
        "step_duration": [0.5, 0.8],
        "double_support_fraction": [0.25, 0.4],
    }
    assert "--within=step_duration=0.5:0.8" in data["command"]
    for row in data["samples"]["results"]:
        g = row["gait"]
        assert 0.5 <= g["step_duration"] <= 0.8
        assert 0.25 <= g["double_support_duration"] / g["step_duration"] <= 0.4 + BOUND_TOLERANCE


def test_samples_reach_the_corners_of_the_envelope():
    gaits = sample_gaits(400, 0)
    assert min(g["step_duration"] for g in gaits) <= 0.55
    assert max(g["step_duration"] for g in gaits) >= 1.95
    assert min(g["step_length"] for g in gaits) == -0.2
    assert max(g["step_length"] for g in gaits) >= 0.29
    assert {g["steps"] for g in gaits} >= {1, 40}


@pytest.mark.parametrize("n", [2, 5, 11])
@pytest.mark.parametrize("name", ["sd_dsd", "sl_sw"])
def test_grids_have_the_requested_shape_row_by_row(name, n):
    grid = grid_gaits(name, n)
    assert grid.shape == (n, n) and len(grid.gaits) == n * n
    assert len(set(grid.x_values)) == n and len(set(grid.y_values)) == n
    for i, y in enumerate(grid.y_values):
        for j, x in enumerate(grid.x_values):
            g = grid.gaits[i * n + j]
            assert ENVELOPE.contains(g), ENVELOPE.violations(g)
            if name == "sd_dsd":
                assert g["step_duration"] == x
                assert y * x - 0.01 < g["double_support_duration"] <= y * x + BOUND_TOLERANCE
                assert g["step_width"] == 0.1  # ten_steps
            else:
                assert (g["step_length"], g["step_width"]) == (x, y)
                assert (g["step_duration"], g["double_support_duration"]) == (1.0, 0.2)


def test_grid_axes_span_the_envelope():
    sd_dsd, sl_sw = grid_gaits("sd_dsd", 4), grid_gaits("sl_sw", 4)
    assert (sd_dsd.x_values[0], sd_dsd.x_values[-1]) == (0.5, 2.0)
    assert (sd_dsd.y_values[0], sd_dsd.y_values[-1]) == (0.0, 0.4)
    assert (sl_sw.x_values[0], sl_sw.x_values[-1]) == (-0.2, 0.3)
    assert (sl_sw.y_values[0], sl_sw.y_values[-1]) == (0.1, 0.2)  # the sole width, on the lattice


def test_the_step_duration_map_cuts_the_step_length_to_the_speed_limit():
    grid = grid_gaits("sd_dsd", 3, base_gait=Gait(step_length=0.3, step_width=0.1))
    by_sd = {g["step_duration"]: g["step_length"] for g in grid.gaits}
    assert by_sd == {0.5: 0.25, 1.25: 0.3, 2.0: 0.3}


def test_a_grid_finer_than_the_lattice_is_refused_naming_the_option():
    with pytest.raises(ScenarioError, match="--grid.*at most 11"):
        grid_gaits("sl_sw", 12)


def test_feet_collide_when_the_width_less_the_lateral_advance_is_under_the_sole():
    assert feet_collide({"step_width": 0.15, "step_lateral": 0.06}, FOOT_WIDTH_M)
    assert feet_collide({"step_width": 0.15, "step_lateral": -0.06}, FOOT_WIDTH_M)
    assert not feet_collide({"step_width": 0.15, "step_lateral": 0.05}, FOOT_WIDTH_M)
    assert feet_collide({"step_width": 0.09, "step_lateral": 0.0}, FOOT_WIDTH_M)
    assert not feet_collide({"step_width": FOOT_WIDTH_M, "step_lateral": 0.0}, FOOT_WIDTH_M)


def test_the_criteria_hold_at_their_bounds_and_fail_just_past_them():
    def summary(rms_y: float, landing: float, status: str = "ok") -> dict:
        return {
            "status": status,
            "rms_dcm_error_m": {"x": 0.0, "y": rms_y},
            "max_landing_error_m": landing,
        }

    assert meets_criteria(summary(MAX_DCM_RMS_M, MAX_LANDING_ERROR_M))
    assert not meets_criteria(summary(MAX_DCM_RMS_M + 1e-4, 0.0))
    assert not meets_criteria(summary(0.0, MAX_LANDING_ERROR_M + 1e-4))
    assert not meets_criteria(summary(0.0, 0.0, status="fell"))


# -- the runs ----------------------------------------------------------------------------------
def test_a_gait_the_loader_refuses_is_recorded_as_refused_not_as_a_fall():
    overlapping = {**WALKING, "step_width": 0.09}  # narrower than the soles
    (r,) = run_envelope([overlapping], backend="lipm", jobs=1)
    assert r.status == "refused" and r.feet_collide
    assert not r.walks and not r.meets_criteria
    assert r.fall_time_s is None and r.rms_dcm_error_m is None
    assert "gait.step_width" in r.reason
    counts = count_results([r])
    assert counts["refused"] == 1 and counts["falls"] == 0


def test_refused_means_exactly_that_the_loader_raised():
    """Sideways collisions: whatever the loader decides (it is being taught them), we follow it."""
    colliding = {**WALKING, "step_width": 0.15, "step_lateral": 0.1}
    (r,) = run_envelope([colliding], backend="lipm", jobs=1)
    try:
        load_scenario("ten_steps", [f"gait.{k}={v!r}" for k, v in colliding.items()])
    except ScenarioError:
        assert r.status == "refused"
    else:
        assert r.status != "refused"
    assert r.feet_collide


def test_two_jobs_give_the_same_results_in_the_same_order_as_one():
    gaits = [WALKING, {**WALKING, "step_width": 0.09}, {**WALKING, "step_length": -0.1}]
    one = [r.to_dict() for r in run_envelope(gaits, backend="lipm", jobs=1)]
    two = [r.to_dict() for r in run_envelope(gaits, backend="lipm", jobs=2)]
    for a, b in zip(one, two, strict=True):
        a.pop("wall_time_s"), b.pop("wall_time_s")
        assert a == b
    assert [r["status"] for r in one] == ["ok", "refused", "ok"]


# -- the command line --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_envelope(tmp_path_factory):
    """``walker envelope --backend lipm --grid 2 --samples 2 --jobs 2`` in a fresh directory."""
    cwd = tmp_path_factory.mktemp("envelope")
    args = ["envelope", "--backend", "lipm", "--grid", "2", "--samples", "2", "--jobs", "2"]
    r = subprocess.run(
        [*WALKER, *args, "--out", "out"], cwd=cwd, capture_output=True, text=True, timeout=300
    )
    return cwd / "out", r


def test_the_tiny_lipm_envelope_writes_json_and_png_and_exits_zero(tiny_envelope):
    out, r = tiny_envelope
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "envelope.json").read_text())
    for key in ("settings", "envelope", "criteria", "maps", "samples", "counts", "command"):
        assert key in data, key
    assert data["settings"]["backend"] == "lipm" and data["settings"]["grid"] == 2
    assert set(data["maps"]) == {"sd_dsd", "sl_sw"}
    rows = [row for m in data["maps"].values() for row in m["results"]]
    rows += data["samples"]["results"]
    assert len(rows) == 2 * 2 * 2 + 2 == data["counts"]["total"]
    for m in data["maps"].values():
        assert m["shape"] == [2, 2] and len(m["results"]) == 4
    for row in rows:
        for key in RESULT_FIELDS:
            assert key in row, key
        assert row["status"] in ("ok", "fell", "diverged", "ik_failed", "refused")
        assert set(row["rms_dcm_error_m"] or {"x", "y"}) == {"x", "y"}
    assert data["criteria"]["max_dcm_rms_m"] == MAX_DCM_RMS_M
    png = (out / "envelope.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 10_000


def test_the_tiny_envelope_prints_a_line_per_gait_and_the_summary(tiny_envelope):
    out, r = tiny_envelope
    data = json.loads((out / "envelope.json").read_text())
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 10 + 2  # ten gaits, the summary, the files written
    summary = re.match(
        r"(\d+) of (\d+) gaits walk within the criteria; (\d+) fall; (\d+) refused", lines[-2]
    )
    assert summary is not None, lines[-2]
    c = data["counts"]
    assert [int(v) for v in summary.groups()] == [c["meets_criteria"], 10, c["falls"], c["refused"]]
    assert "envelope.json" in lines[-1] and "envelope.png" in lines[-1]


def _first_loadable_seed() -> int:
    """A seed whose first random gait the loader accepts (so the run is attempted)."""
    for seed in range(100):
        try:
            load_scenario("ten_steps", gait_overrides(sample_gaits(1, seed)[0]))
        except ScenarioError:
            continue
        return seed
    raise AssertionError("no loadable sample in 100 seeds")


_FIRST_LOADABLE_SEED = _first_loadable_seed()


def test_a_crashed_run_exits_one_and_still_writes_the_files(tmp_path):
    with mock.patch("walker.runner.run", side_effect=RuntimeError("boom")):
        code, stdout, stderr = _main(
            [
                "envelope",
                "--backend",
                "lipm",
                "--grid",
                "0",
                "--samples",
                "1",
                "--seed",
                str(_FIRST_LOADABLE_SEED),
                "--out",
                str(tmp_path),
            ]
        )
    assert code == 1
    assert "CRASHED: RuntimeError: boom" in stdout and "crashed" in stderr
    data = json.loads((tmp_path / "envelope.json").read_text())
    assert data["samples"]["results"][0]["status"] == "crashed"
    assert (tmp_path / "envelope.png").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--jobs", "0"], "--jobs"),
        (["--jobs", "x"], "--jobs"),
        (["--grid", "1"], "--grid"),
        (["--grid", "-2"], "--grid"),
        (["--grid", "12"], "--grid"),
        (["--samples", "-1"], "--samples"),
        (["--seed", "-1"], "--seed"),
        (["--grid", "0", "--samples", "0"], "nothing to run"),
        (["--backend", "ode"], "unknown backend"),
        (["--out", "a_file"], "--out"),
        (["--within", "step_duration=0.4:0.8"], "--within: field 'step_duration'"),
        (["--within", "speed=0:1"], "--within: field 'speed'"),
        (["--within", "step_length"], "FIELD=LO:HI"),
    ],
)
def test_bad_arguments_exit_two_name_the_argument_and_run_nothing(tmp_path, args, needle):
    (tmp_path / "a_file").write_text("")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with mock.patch("walker.runner.run", side_effect=AssertionError("ran")):
            code, _, stderr = _main(["envelope", "--backend", "lipm", *args])
    finally:
        os.chdir(cwd)
    assert code == 2, stderr
    assert needle in stderr and "Traceback" not in stderr
    assert sorted(os.listdir(tmp_path)) == ["a_file"]  # nothing written

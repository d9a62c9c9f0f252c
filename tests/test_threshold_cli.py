"""``walker threshold`` and ``walker map`` as a user runs them: a subprocess, outside the repo."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from walker.push.map import ABLATIONS
from walker.scenario import load_scenario

pytestmark = pytest.mark.xdist_group("test_threshold_cli")  # its module fixtures once

WALKER = [sys.executable, "-m", "walker.cli"]
FAST = ["--backend", "lipm", "--set", "gait.steps=4", "--resolution", "50"]  # ~10 runs of 7 s
FIELDS = (
    "direction_deg", "push_time_s", "duration_s", "max_force_n", "impulse_ns", "delta_v_mps",
    "dcm_jump_m", "omega_1ps", "bound_force_n", "bound_force_with_step_n", "fraction_of_bound",
    "sims", "wall_time_s", "backend", "scenario", "step_adjustment", "survived_at_max",
    "fell_at_max_plus_resolution", "resolution_n", "direction_frame",
)  # fmt: skip
PHYSICS_TOLERANCE = 1e-9  # relative, for the unit conversions


def _walker(args, cwd):
    return subprocess.run([*WALKER, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def forward_runs(tmp_path_factory):
    """The fast forward threshold with --jobs 1 and --jobs 2: (result dicts, stdouts)."""
    cwd = tmp_path_factory.mktemp("threshold")
    out = {}
    for jobs in (1, 2):
        r = _walker(["threshold", *FAST, "--jobs", str(jobs), "--json", f"j{jobs}.json"], cwd)
        assert r.returncode == 0, r.stderr
        out[jobs] = (json.loads((cwd / f"j{jobs}.json").read_text()), r.stdout, r.stderr)
    return out


def test_threshold_json_has_every_field_and_the_survive_fall_check_holds(forward_runs):
    result, stdout, stderr = forward_runs[1]
    for key in FIELDS:
        assert key in result, key
    assert result["survived_at_max"] is True and result["fell_at_max_plus_resolution"] is True
    assert result["max_force_n"] > 0 and result["max_force_n"] % 50 == 0
    assert result["direction_deg"] == 0.0 and result["push_time_s"] == 2.5
    assert result["direction_frame"] == "world"  # not the robot's heading on a turning gait
    mass = 30.0
    assert result["impulse_ns"] == pytest.approx(
        result["max_force_n"] * 0.01, rel=PHYSICS_TOLERANCE
    )
    assert result["delta_v_mps"] == pytest.approx(
        result["impulse_ns"] / mass, rel=PHYSICS_TOLERANCE
    )
    assert result["dcm_jump_m"] == pytest.approx(
        result["delta_v_mps"] / result["omega_1ps"], rel=PHYSICS_TOLERANCE
    )
    assert result["fraction_of_bound"] == pytest.approx(
        result["max_force_n"] / result["bound_force_n"], rel=PHYSICS_TOLERANCE
    )
    assert "max force" in stdout and "LIPM bound" in stdout
    # no progress line when stderr is not a terminal: only the old spelling's deprecation
    assert stderr.splitlines() == [
        "walker: --json is deprecated, use --out DIR (it writes DIR/threshold.json)"
    ]


@pytest.mark.slow
def test_the_default_full_body_threshold_prints_every_field_and_its_bracket_holds(tmp_path):
    """The issue's check: ``walker threshold ten_steps --direction forward --json`` (full body),
    on a 3-step walk (8 s; each run from the push at 2.5 s is 5.5 s instead of 12.5 s): the
    recorded full-body thresholds of the whole walk are checked by tests/test_push_thresholds.py."""
    args = ["threshold", "ten_steps", "--direction", "forward", "--resolution", "100"]
    args += ["--set", "gait.steps=3"]
    r = _walker([*args, "--json", "t.json"], tmp_path)  # one job: --jobs 2 is tested below
    assert r.returncode == 0, r.stderr
    result = json.loads((tmp_path / "t.json").read_text())
    for key in FIELDS:
        assert key in result, key
    assert result["backend"] == "mujoco"
    assert result["survived_at_max"] is True and result["fell_at_max_plus_resolution"] is True
    assert result["max_force_n"] >= 0.5 * result["bound_force_n"]  # issue 5's floor


def test_two_jobs_give_the_same_threshold_as_one(forward_runs):
    one, two = forward_runs[1][0], forward_runs[2][0]
    assert two["max_force_n"] == one["max_force_n"]
    assert two["survived_at_max"] and two["fell_at_max_plus_resolution"]
    # How many rounds the parallel search needs depends on which worker finishes first, i.e. on
    # the machine's load: that is a speed figure, measured in benchmarks/, not asserted here.


@pytest.mark.parametrize(
    ("flag", "field"),
    [
        ("--no-fork", "forked"),  # every simulation from t = 0
        ("--full-runs", "until_recovered"),  # every survived push simulated to the walk's end
    ],
)
def test_the_slower_ways_of_searching_give_the_same_threshold_with_the_same_simulations(
    flag, field, forward_runs, tmp_path
):
    # one job, as the default it is compared with: with more, sims counts speculations
    r = _walker(["threshold", *FAST, flag, "--jobs", "1", "--json", "slow.json"], tmp_path)
    assert r.returncode == 0, r.stderr
    slow, default = json.loads((tmp_path / "slow.json").read_text()), forward_runs[1][0]
    assert slow[field] is False and default[field] is True
    assert slow["max_force_n"] == default["max_force_n"] and slow["sims"] == default["sims"]


def test_a_scenario_that_falls_unpushed_reports_no_threshold_and_exits_one(tmp_path):
    r = _walker(
        ["threshold", *FAST, "--set", "controller.feedback=false", "--json", "ff.json"], tmp_path
    )
    assert r.returncode == 1
    result = json.loads((tmp_path / "ff.json").read_text())
    assert result["falls_without_push"] is True and result["max_force_n"] is None
    assert "falls without any push" in r.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--direction", "up"], "--direction"),
        (["--direction", "nan"], "--direction"),
        (["--direction", "700"], "-360 to 360"),  # not wrapped to 340 degrees
        (["--duration", "-0.01"], "--duration"),
        (["--time", "99"], "--time"),
        (["--resolution", "0"], "--resolution"),
        (["--jobs", "0"], "--jobs"),
        (["--backend", "ode"], "unknown backend"),
        (["--set", "gait.steps=-1"], "gait.steps"),
    ],
)
def test_bad_input_exits_two_names_the_option_and_writes_nothing(tmp_path, args, needle):
    r = _walker(["threshold", *args, "--json", "t.json"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert os.listdir(tmp_path) == []


def test_the_map_has_a_timing_ablation_and_every_ablation_loads_whatever_timing_was_set():
    assert list(ABLATIONS) == ["feed_forward", "lqg", "lqg_step", "lqg_step_timing"]
    for user in ([], ["step_adjustment.enabled=true", "step_adjustment.timing=true"]):
        loaded = {a: load_scenario("ten_steps", [*user, *o]) for a, (_, o) in ABLATIONS.items()}
        assert [s.step_adjustment.timing for s in loaded.values()] == [False, False, False, True]
        assert [s.step_adjustment.enabled for s in loaded.values()] == [False, False, True, True]


def test_threshold_takes_timing_through_set_and_refuses_it_without_step_adjustment(tmp_path):
    r = _walker(["threshold", *FAST, "--set", "step_adjustment.timing=true"], tmp_path)
    assert r.returncode == 2 and "step_adjustment.timing" in r.stderr
    assert os.listdir(tmp_path) == []


def test_map_bad_input_exits_two_and_writes_nothing(tmp_path):
    r = _walker(["map", "--directions", "0", "--out", "m"], tmp_path)
    assert r.returncode == 2 and "--directions" in r.stderr
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_map_writes_a_table_and_a_polar_plot_and_resumes_without_recomputing(tmp_path):
    # 200 N resolution (the last --resolution wins): the timing cell (about 2000 N) is the cost
    args = ["map", *FAST, "--resolution", "200", "--directions", "1", "--phases", "1", "--out", "m",
            "--jobs", "2"]  # fmt: skip
    r = _walker(args, tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "m" / "map.json").read_text())
    assert len(data["cells"]) == len(ABLATIONS) * 1 * 1
    assert (tmp_path / "m" / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    by = {(c["ablation"], c["direction_deg"]): c for c in data["cells"]}
    for d in (0.0,):
        assert by[("lqg_step", d)]["max_force_n"] >= by[("lqg", d)]["max_force_n"] > 0
        assert by[("lqg_step_timing", d)]["step_timing"]
        assert by[("feed_forward", d)]["falls_without_push"]  # the unstable LIPM, open loop
    # Resumable: a cell removed is the only one recomputed; the others are kept as they were.
    kept = data["cells"][1:]
    (tmp_path / "m" / "map.json").write_text(json.dumps({**data, "cells": kept}))
    r = _walker(args, tmp_path)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "m" / "map.json").read_text())
    assert len(again["cells"]) == len(data["cells"])
    assert [c for c in again["cells"] if c in kept] == kept
    # Other settings into the same directory are refused rather than mixed in.
    r = _walker(["map", *FAST, "--directions", "2", "--phases", "1", "--out", "m"], tmp_path)
    assert r.returncode == 2 and "--out" in r.stderr

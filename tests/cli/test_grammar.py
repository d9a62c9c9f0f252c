"""One command-line grammar: the same options mean the same on every command, every help line
gives its default, bad input exits 2 having written nothing, and old spellings still work.

Runs that simulate use the reduced model on a four-step walk where the point is the grammar; the
video's fall runs the full body at 64x48 (about 2 s).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import warnings
from dataclasses import replace

import pytest

import walker.cli
import walker.map_cli
import walker.runner
import walker.threshold_cli
from walker.cli import _PLUGINS, BACKENDS, _build_parser, _HelpFormatter, default_jobs, main
from walker.errors import WalkerError
from walker.push.map import ABLATIONS
from walker.scenario import bundled_scenarios, load_scenario

pytestmark = pytest.mark.xdist_group("test_grammar")  # its module fixtures once

WALKER = [sys.executable, "-m", "walker.cli"]
COMMANDS = ("run", "list", "model", *_PLUGINS)
WITH_BACKEND = ("run", "threshold", "map", "video", "envelope")
WITH_JOBS = ("threshold", "map", "envelope")
FAST = ["--backend", "lipm", "--set", "gait.steps=4", "--resolution", "50", "--jobs", "1"]
THRESHOLD_KEYS = (
    "max_force_n",
    "direction_deg",
    "bound_force_n",
    "survived_at_max",
    "seed",
    "generated_at",
)
COST = {"wall_time_s", "sims", "rounds", "jobs"}  # how a result was found, not what it is


def _subparser(command: str) -> argparse.ArgumentParser:
    parser = _build_parser(command)
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices[command]


def _status(argv) -> int:
    """main(argv)'s exit status, also when argparse refuses the arguments (it exits)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _walker(args, cwd, **env):
    return subprocess.run(
        [*WALKER, *args], cwd=cwd, capture_output=True, text=True, timeout=600,
        env={**os.environ, **env},
    )  # fmt: skip


# -- help ------------------------------------------------------------------------------------------
def test_walker_help_gives_every_command_a_one_line_description(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    sub = next(a for a in _build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert set(helps) == set(COMMANDS)
    for name, help_text in helps.items():
        assert help_text and f"{name} {' '.join(help_text.split())}" in text, name


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_a_description_and_every_help_line_gives_its_default(command, capsys):
    parser = _subparser(command)
    assert parser.description and len(parser.description) > 20
    formatter = _HelpFormatter(prog="walker")
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        help_text = formatter._expand_help(action)
        assert "default" in help_text, (command, action.option_strings or action.dest, help_text)
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert " ".join(parser.description.split()) in " ".join(out.split())


# -- --backend, --jobs ------------------------------------------------------------------------------
def test_the_clis_backends_are_the_runners():
    assert BACKENDS == walker.runner.BACKENDS


@pytest.mark.parametrize("command", WITH_BACKEND)
def test_an_unknown_backend_exits_2_listing_the_choices_and_writes_nothing(
    command, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    assert _status([command, "--backend", "foo", "--out", "o"]) == 2
    err = capsys.readouterr().err
    assert "--backend" in err and "'foo'" in err and "lipm, mujoco" in err
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", WITH_JOBS)
def test_jobs_defaults_to_the_machines_cores(command):
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert default_jobs() == cores
    args = _build_parser(command).parse_args([command])
    assert args.jobs == cores


@pytest.mark.parametrize("command", WITH_JOBS)
@pytest.mark.parametrize("jobs", ["0", "-2", "x"])
def test_a_bad_jobs_count_exits_2_naming_it(command, jobs, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _status([command, "--backend", "lipm", "--jobs", jobs, "--out", "o"]) == 2
    assert "--jobs" in capsys.readouterr().err and os.listdir(tmp_path) == []


# -- threshold: --out, --angle, --seed and the old spellings ----------------------------------------
@pytest.fixture(scope="module")
def left_pushes(tmp_path_factory):
    """``threshold --angle left --out D`` and the old ``--direction left`` (default directory),
    in process: (cwd, {spelling: (exit status, stdout, stderr, walker's deprecation warnings)})."""
    cwd = tmp_path_factory.mktemp("grammar")
    runs = {}
    here = os.getcwd()
    os.chdir(cwd)
    try:
        for spelling, extra in (("--angle", ["--out", "D"]), ("--direction", [])):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                out, err, code = _capture(["threshold", *FAST, spelling, "left", *extra])
            ours = [
                str(w.message)
                for w in caught
                if issubclass(w.category, DeprecationWarning)
                and "deprecated, use" in str(w.message)
            ]
            runs[spelling] = (code, out, err, ours)
    finally:
        os.chdir(here)
    return cwd, runs


def _capture(argv):
    """main(argv) with stdout and stderr captured: (stdout, stderr, exit status)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = _status(argv)
    return out.getvalue(), err.getvalue(), code


def test_threshold_out_writes_threshold_json_into_the_directory(left_pushes):
    cwd, runs = left_pushes
    code, out, err, deprecations = runs["--angle"]
    assert code == 0, err
    assert deprecations == []
    result = json.loads((cwd / "D" / "threshold.json").read_text())
    for key in THRESHOLD_KEYS:
        assert key in result, key
    assert result["direction_deg"] == 90.0 and result["backend"] == "lipm"
    assert result["seed"] == load_scenario("ten_steps").simulation.seed
    assert f"wrote {os.path.join('D', 'threshold.json')}" in out
    assert err == ""


def test_the_old_direction_gives_the_same_threshold_with_a_deprecation_on_stderr(left_pushes):
    cwd, runs = left_pushes
    code, out, err, deprecations = runs["--direction"]
    assert code == 0, err
    assert deprecations == ["--direction is deprecated, use --angle"]
    assert err.splitlines() == ["walker: --direction is deprecated, use --angle"]  # seen
    default = cwd / "runs" / "ten_steps_threshold" / "threshold.json"  # no --out: the default
    assert f"wrote {os.path.join('runs', 'ten_steps_threshold', 'threshold.json')}" in out
    old, new = (
        json.loads(default.read_text()),
        json.loads((cwd / "D" / "threshold.json").read_text()),
    )
    assert {k: v for k, v in old.items() if k not in COST} == {
        k: v for k, v in new.items() if k not in COST
    }


def test_the_old_json_file_still_writes_there_only_and_says_what_replaces_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.warns(DeprecationWarning, match="--json is deprecated"):
        out, err, code = _capture(["threshold", *FAST, "--resolution", "200", "--json", "t.json"])
    assert code == 0, err
    assert "use --out DIR" in err and "threshold.json" in err
    assert os.listdir(tmp_path) == ["t.json"]  # not also runs/...
    assert json.loads((tmp_path / "t.json").read_text())["max_force_n"] > 0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--angle", "up"], "--angle"),
        (["--direction", "up"], "must be one of forward"),
        (["--angle", "400"], "-360 to 360"),
        (["--seed", "-1"], "--seed"),
        (["--seed", "x"], "--seed"),
        (["--set", "gait.steps=-1"], "gait.steps"),
    ],
)
@pytest.mark.filterwarnings("ignore:--direction is deprecated")
def test_threshold_bad_input_exits_2_and_creates_no_out(args, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out, err, code = _capture(["threshold", "--backend", "lipm", *args, "--out", "D"])
    assert code == 2, err
    assert needle in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_threshold_names_the_spelling_the_user_typed_in_its_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.warns(DeprecationWarning):
        _, err, code = _capture(["threshold", "--direction", "up", "--out", "D"])
    assert code == 2 and "walker: error: --direction" in err


class _Stop(WalkerError):
    """Raised by a stand-in once it has seen what the command passed it."""


def test_threshold_seed_reaches_the_scenario_as_walker_run_seed_does(monkeypatch):
    seen = []

    def fake_find_threshold(scenario, *args, **kwargs):
        seen.append(scenario)
        raise _Stop("stop")

    monkeypatch.setattr(walker.threshold_cli, "find_threshold", fake_find_threshold)
    sets = ["--set", "gait.steps=4"]
    assert main(["threshold", "noise", "--backend", "lipm", *sets, "--seed", "7"]) == 1
    assert main(["threshold", "noise", "--backend", "lipm", *sets]) == 1
    seeded, default = seen
    # walker run --seed S runs load_scenario(...).with_seed(S) (walker.runner.Walk)
    assert seeded == load_scenario("noise", ["gait.steps=4"]).with_seed(7)
    assert default == load_scenario("noise", ["gait.steps=4"]) and default.simulation.seed == 0


def test_map_seed_reaches_every_cells_scenario(monkeypatch, tmp_path):
    seen = {}

    def fake_compute_map(name, out, **kwargs):
        seen.update(name=name, out=out, **kwargs)
        raise _Stop("stop")

    monkeypatch.setattr(walker.map_cli, "compute_map", fake_compute_map)
    out = str(tmp_path / "m")
    assert main(["map", "noise", "--backend", "lipm", "--set", "gait.steps=4", "--seed", "7",
                 "--out", out]) == 1  # fmt: skip
    assert "--seed 7" in seen["command"]
    for ablation, (_, extra) in ABLATIONS.items():  # as walker.push.map._cell loads a cell's
        cell = load_scenario("noise", [*seen["overrides"], *extra])
        expected = load_scenario("noise", ["gait.steps=4", *extra]).with_seed(7)
        assert replace(cell, source="") == replace(expected, source=""), ablation  # source: text


@pytest.mark.parametrize(("args", "needle"), [(["--seed", "-1"], "--seed")])
def test_map_bad_seed_exits_2_and_creates_no_out(args, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _status(["map", "--backend", "lipm", *args, "--out", "m"]) == 2
    assert needle in capsys.readouterr().err and os.listdir(tmp_path) == []


def test_a_map_does_not_depend_on_its_jobs(tmp_path):
    """One lipm cell with one and with two jobs, the seed given: the same map but for the cost."""
    args = ["map", "--backend", "lipm", "--set", "gait.steps=4", "--resolution", "50", "--seed",
            "3", "--directions", "1", "--phases", "1", "--ablations", "lqg"]  # fmt: skip
    maps = []
    for jobs in ("1", "2"):
        out, err, code = _capture([*args, "--jobs", jobs, "--out", str(tmp_path / jobs)])
        assert code == 0, err
        maps.append(json.loads((tmp_path / jobs / "map.json").read_text()))
    one, two = maps
    assert one["settings"] == two["settings"]
    assert one["settings"]["overrides"] == ["gait.steps=4", "simulation.seed=3"]
    strip = [{k: v for k, v in c.items() if k not in COST} for m in maps for c in m["cells"]]
    assert len(strip) == 2 and strip[0] == strip[1] and strip[0]["max_force_n"] > 0


# -- list, model ------------------------------------------------------------------------------------
def test_walker_list_json_names_every_bundled_scenario_and_robot(capsys):
    assert main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [s["name"] for s in data["scenarios"]]
    assert names == list(bundled_scenarios())
    by = {s["name"]: s for s in data["scenarios"]}
    assert by["ten_steps"]["robot"] == "biped" and "ten-step" in by["ten_steps"]["description"]
    assert by["humanoid_ten_steps"]["robot"] == "humanoid"
    robots = {r["name"]: r for r in data["robots"]}
    assert {"biped", "humanoid"} <= set(robots)
    assert "ten_steps" in robots["biped"]["scenarios"]
    assert sorted(n for r in robots.values() for n in r["scenarios"]) == sorted(names)


def test_walker_model_json_is_the_report_as_json(capsys):
    assert main(["model", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["base_body"] == "pelvis" and report["drive"] == "impedance"
    assert report["total_mass_kg"]["mujoco"] == pytest.approx(30.0)


# -- video ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "scenario", "file"),
    [
        (["ten_steps", "walk.mp4"], "ten_steps", "walk.mp4"),  # as it always was
        (["ten_steps", "--set", "gait.steps=1", "walk.mp4"], "ten_steps", "walk.mp4"),
        (["--fps", "10", "noise", "walk.mp4"], "noise", "walk.mp4"),
        (["noise"], "noise", None),
        ([], "ten_steps", None),
    ],
)
def test_video_takes_scenario_and_file_anywhere_among_the_options(argv, scenario, file):
    args = _build_parser("video").parse_args(["video", *argv])
    assert args.scenario == scenario and (None if args.file is None else str(args.file)) == file


def test_a_lone_mp4_is_the_file_of_the_default_scenario(monkeypatch, tmp_path):
    seen = []

    def fake_run(scenario, **kwargs):
        seen.append(scenario)
        raise _Stop("stop")

    monkeypatch.setattr(walker.runner, "run", fake_run)
    assert main(["video", str(tmp_path / "walk.mp4")]) == 1
    assert seen[0].name == "ten_steps"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--width", "63"], "--width"),
        (["--backend", "lipm"], "qpos"),
        (["--seed", "-1"], "--seed"),
        (["--out", "a_file"], "--out"),
        (["nope"], "not a bundled scenario"),
    ],
)
def test_video_bad_input_exits_2_before_the_run_and_writes_nothing(
    args, needle, tmp_path, monkeypatch, capsys
):
    (tmp_path / "a_file").write_text("")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(walker.runner, "run", lambda *a, **k: pytest.fail("ran"))
    out = [] if "--out" in args else ["--out", "D"]
    assert _status(["video", *args, *out]) == 2
    assert needle in capsys.readouterr().err
    assert os.listdir(tmp_path) == ["a_file"]


def test_walker_video_exits_1_on_a_fall_and_still_writes_the_video(tmp_path):
    push = "pushes.0.force=[3000,0,0]"  # far beyond what the biped survives
    r = _walker(
        ["video", "push_forward_90", "--set", push, "--width", "64", "--height", "48",
         "--out", "D"],
        tmp_path, MUJOCO_GL="egl",
    )  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "fell" in r.stdout
    video = tmp_path / "D" / "video.mp4"
    assert video.stat().st_size > 0 and os.listdir(tmp_path / "D") == ["video.mp4"]

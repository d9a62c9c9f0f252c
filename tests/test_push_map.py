"""The push map: warm-started cells, retries and failed cells, and the same map on every executor."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import subprocess
import sys
from pathlib import Path
from unittest import mock

import pytest

from walker.cli import main
from walker.map_cli import format_map
from walker.push import compute_map
from walker.push import map as push_map
from walker.push.executors import CELL_ATTEMPTS, CellFailure, cell_pool, run_cells
from walker.versions import machine

pytestmark = pytest.mark.xdist_group("test_push_map")  # its module fixtures once

SMALL = {
    "overrides": ("gait.steps=4",),
    "directions": 2,
    "phases": 1,
    "backend": "lipm",
    "resolution": 50.0,
}  # 8 cells of ~9 s lipm walks, about 60 simulations
# the maps that are compared with warm_map cell by cell take two of its ablations (the timing
# cells cost the most): LQG, then step adjustment warm-started from it
PAIR = ("lqg", "lqg_step")
# what may differ between two maps with the same thresholds: their cost, and how they ran
COST = ("wall_time_s", "sims", "rounds", "forked", "jobs", "guess_n", "guess_step_n")
HAS_RAY = importlib.util.find_spec("ray") is not None


def _thresholds(data: dict, ablations: tuple[str, ...] | None = None) -> dict:
    return {
        (c["ablation"], c["push_time_s"], c["direction_deg"]): {
            k: v for k, v in c.items() if k not in COST
        }
        for c in data["cells"]
        if ablations is None or c["ablation"] in ablations
    }


@pytest.fixture(scope="module")
def warm_map(tmp_path_factory):
    return compute_map("ten_steps", tmp_path_factory.mktemp("warm"), **SMALL)


@pytest.mark.slow
def test_a_warm_started_map_equals_the_cold_map_cell_by_cell(warm_map, tmp_path):
    cold = compute_map("ten_steps", tmp_path, warm=False, ablations=PAIR, **SMALL)
    assert len(cold["cells"]) == 4 and len(warm_map["cells"]) == 8
    assert _thresholds(warm_map, PAIR) == _thresholds(cold)
    assert [c for c in warm_map["cells"] if c["guess_n"] is not None]  # guesses were used
    assert all(c["guess_n"] is None for c in cold["cells"])
    assert warm_map["failed"] == cold["failed"] == []
    # (whether it saves simulations depends on how close neighbours are: benchmarks/ says)


@pytest.mark.slow
def test_every_ablation_that_adds_something_survives_what_the_one_before_it_does(warm_map):
    """feed_forward < lqg <= lqg_step <= lqg_step_timing, cell by cell, less one resolution:
    step adjustment and then timing never make a push worse (docs/pushes.md), as on a lipm map
    of 8 directions x 4 phases at 25 N."""
    order = tuple(push_map.ABLATIONS)  # each adds to the one before
    by = {(c["ablation"], c["push_time_s"], c["direction_deg"]): c for c in warm_map["cells"]}
    cells = {(t, d) for _, t, d in by}
    assert order == ("feed_forward", "lqg", "lqg_step", "lqg_step_timing")
    assert len(cells) == 2 and warm_map["failed"] == []
    resolution = warm_map["settings"]["resolution_n"]
    for t, d in cells:
        assert by[("feed_forward", t, d)]["falls_without_push"]  # lipm: before any push
        for before, after in zip(order[1:], order[2:], strict=False):
            survived = by[(before, t, d)]["max_force_n"]
            assert by[(after, t, d)]["max_force_n"] >= survived - resolution, (after, t, d)


def test_the_neighbour_each_cell_starts_from_is_fixed_in_advance():
    source = push_map._warm_source
    # 8 directions fan out both ways from direction 0: 1 <- 0, 4 <- 3, 7 <- 0, 5 <- 6
    assert [source("lqg", 2, j, 8) for j in (1, 4, 7, 5)] == [
        ("lqg", 2, 0), ("lqg", 2, 3), ("lqg", 2, 0), ("lqg", 2, 6),
    ]  # fmt: skip
    assert source("lqg_step", 1, 0, 8) == ("lqg", 1, 0)  # direction 0: the previous ablation
    assert source("feed_forward", 1, 0, 8) is None  # the first ablation's starts cold


@pytest.mark.slow
def test_each_map_cell_starts_from_its_neighbours_threshold(warm_map):
    by = {(c["ablation"], c["direction_deg"]): c for c in warm_map["cells"]}
    for ablation in ("lqg", "lqg_step", "lqg_step_timing"):
        assert by[(ablation, 180.0)]["guess_n"] == by[(ablation, 0.0)]["max_force_n"]
    # direction 0 from the previous ablation's; the first ablation's starts cold
    assert by[("lqg_step", 0.0)]["guess_n"] == by[("lqg", 0.0)]["max_force_n"]
    assert by[("feed_forward", 0.0)]["guess_n"] is None
    assert by[("lqg", 0.0)]["guess_n"] is None  # feed-forward falls unpushed: nothing to start from


def test_each_map_cell_records_the_machine_that_computed_it(warm_map):
    # the cells' last bits depend on the CPU's BLAS kernels (walker.versions); on a Ray cluster
    # each cell names its own node's
    assert [c["machine"] for c in warm_map["cells"]] == [machine()] * len(warm_map["cells"])


@pytest.mark.slow
def test_two_worker_processes_make_the_same_map_as_one(warm_map, tmp_path):
    two = compute_map("ten_steps", tmp_path, jobs=2, ablations=PAIR, **SMALL)
    assert _thresholds(two) == _thresholds(warm_map, PAIR)
    # and the same guesses: which neighbour a cell starts from does not depend on timing (the
    # pair's first ablation, lqg, starts cold at direction 0 as it does after feed-forward)
    in_pair = [c for c in warm_map["cells"] if c["ablation"] in PAIR]
    assert [c["guess_n"] for c in two["cells"]] == [c["guess_n"] for c in in_pair]


@pytest.mark.slow
def test_a_larger_first_warm_step_gives_the_same_map_where_survival_is_monotone(warm_map, tmp_path):
    """``warm_step`` 0.3: each warm cell steps first by 30 % of its guess (rounded to the 50 N
    lattice), and the cells are those of the default map; it records the step it took."""
    wide = compute_map("ten_steps", tmp_path, warm_step=0.3, ablations=PAIR, **SMALL)
    assert _thresholds(wide) == _thresholds(warm_map, PAIR)
    assert wide["settings"]["warm_step"] == 0.3
    assert "warm_step" not in warm_map["settings"]  # the default map's settings are unchanged
    resolution = SMALL["resolution"]
    for c in wide["cells"]:
        if c["guess_n"] is None:
            assert c["guess_step_n"] is None
        else:
            lattice = max(1, round(0.3 * round(c["guess_n"] / resolution)))
            assert c["guess_step_n"] == lattice * resolution
    steps = [c["guess_step_n"] for c in wide["cells"] if c["guess_step_n"] is not None]
    assert steps and max(steps) > resolution  # some cell stepped by more than one resolution
    default = [c["guess_step_n"] for c in warm_map["cells"] if c["guess_n"] is not None]
    assert default and set(default) == {resolution}


# -- retries and failures ------------------------------------------------------------------------
def _flaky(marker: str, fail_times: int, value: int) -> int:
    """Fails its first ``fail_times`` calls (counted in a file, so across processes)."""
    path = Path(marker)
    calls = int(path.read_text()) if path.exists() else 0
    path.write_text(str(calls + 1))
    if calls < fail_times:
        raise RuntimeError(f"attempt {calls + 1} failed")
    return value


def _dies_once(marker: str, value: int) -> int:
    """Kills its worker process on the first call (a lost worker), then returns ``value``."""
    path = Path(marker)
    if not path.exists():
        path.write_text("died")
        os._exit(1)
    return value


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failed_cell_is_retried_once_then_reported_with_its_reason(jobs, tmp_path):
    cells = [
        (str(tmp_path / "a"), 1, 10),
        (str(tmp_path / "b"), 5, 20),
        (str(tmp_path / "c"), 0, 30),
    ]
    with cell_pool("processes", jobs) as pool:
        got = dict(run_cells(_flaky, len(cells), lambda i: cells[i], pool))
    assert got[0] == 10 and got[2] == 30  # the first failed once: its retry is the answer
    assert got[1] == CellFailure("RuntimeError: attempt 2 failed", CELL_ATTEMPTS)
    assert (tmp_path / "b").read_text() == str(CELL_ATTEMPTS)  # tried twice, not more


def test_a_cell_whose_worker_process_dies_is_run_again_on_a_new_worker(tmp_path):
    cells = [(str(tmp_path / "a"), 1), (str(tmp_path / "b"), 2)]
    (tmp_path / "b").write_text("")  # only the first cell's worker dies (the other may be
    # running when it does: the broken pool fails it too, and it is retried as well)
    with cell_pool("processes", 2) as pool:
        got = dict(run_cells(_dies_once, len(cells), lambda i: cells[i], pool))
    assert got == {0: 1, 1: 2}


def test_a_map_records_a_failing_cell_apart_from_the_thresholds_and_a_rerun_fills_it(tmp_path):
    real = push_map._cell
    small = {**SMALL, "overrides": ("gait.steps=3",), "resolution": 200.0, "ablations": PAIR}

    def broken(*args):
        if args[2] == "lqg" and args[4] == 180.0:
            raise RuntimeError("the simulation blew up")
        return real(*args)

    with mock.patch.object(push_map, "_cell", broken):
        data = compute_map("ten_steps", tmp_path, **small)
    assert [(f["ablation"], f["direction_deg"]) for f in data["failed"]] == [("lqg", 180.0)]
    assert data["failed"][0]["failure"] == "RuntimeError: the simulation blew up"
    assert data["failed"][0]["attempts"] == CELL_ATTEMPTS
    assert ("lqg", 180.0) not in {(c["ablation"], c["direction_deg"]) for c in data["cells"]}
    assert len(data["cells"]) == 3
    on_disk = json.loads((tmp_path / "map.json").read_text())
    assert on_disk["failed"] == data["failed"] and len(on_disk["cells"]) == 3
    assert "failed after 2 attempts: lqg 180 deg" in format_map(data)
    again = compute_map("ten_steps", tmp_path, **small)  # only the failed cell runs again
    assert again["failed"] == [] and len(again["cells"]) == 4
    assert [c for c in again["cells"] if c in data["cells"]] == data["cells"]


def _cli(args: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(args)
    return rc, err.getvalue()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--executor", "dask"], "--executor"),
        (["--address", "localhost:6379"], "--address"),
    ],
)
def test_a_bad_executor_or_an_address_without_ray_exits_two_naming_it(args, needle, tmp_path):
    rc, err = _cli(["map", "--backend", "lipm", *args, "--out", str(tmp_path / "m")])
    assert rc == 2 and needle in err
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("value", ["-0.1", "1.5", "nan"])
def test_a_bad_warm_step_exits_two_naming_it_and_writes_nothing(value, tmp_path):
    rc, err = _cli(["map", "--backend", "lipm", "--warm-step", value, "--out", str(tmp_path / "m")])
    assert rc == 2 and "--warm-step" in err and "from 0 to 1" in err
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("ablations", ["lqg,bogus", "lqg,lqg", ","])
def test_bad_ablations_exit_two_naming_them_and_write_nothing(ablations, tmp_path):
    rc, err = _cli(
        ["map", "--backend", "lipm", "--ablations", ablations, "--out", str(tmp_path / "m")]
    )
    assert rc == 2 and "--ablations" in err and "lqg_step_timing" in err  # what is allowed
    assert not (tmp_path / "m").exists()


def test_a_maps_ablations_keep_their_order_whatever_order_they_are_given_in():
    assert push_map.check_ablations(("lqg_step_timing", "lqg")) == ("lqg", "lqg_step_timing")
    assert push_map.map_cells(1, [2.5], ("lqg", "lqg_step")) == [
        ("lqg", 0, 2.5, 0.0), ("lqg_step", 0, 2.5, 0.0),
    ]  # fmt: skip
    # direction 0 of a map's first ablation starts cold, whichever that is
    assert push_map._warm_source("lqg_step", 0, 0, 2, ("lqg_step", "lqg_step_timing")) is None


def test_ray_when_it_is_not_installed_exits_two_naming_executor_and_the_extra(tmp_path):
    with mock.patch.dict(sys.modules, {"ray": None}):  # import ray raises ImportError
        rc, err = _cli(["map", "--backend", "lipm", "--executor", "ray", "--out", str(tmp_path)])
    assert rc == 2 and "--executor" in err and "walker[cluster]" in err
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
@pytest.mark.skipif(not HAS_RAY, reason="ray is not installed (pip install 'walker[cluster]')")
def test_a_map_on_a_local_ray_with_two_cpus_equals_the_process_map_cell_by_cell(warm_map, tmp_path):
    # the command of docs/pushes.md
    args = ["map", "ten_steps", "--backend", "lipm", "--set", "gait.steps=4", "--directions", "2",
            "--phases", "1", "--resolution", "50", "--ablations", ",".join(PAIR),
            "--executor", "ray", "--jobs", "2"]  # fmt: skip
    r = subprocess.run([sys.executable, "-m", "walker.cli", *args, "--out", "map"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr
    tmp_path = tmp_path / "map"
    ray_map = json.loads((tmp_path / "map.json").read_text())
    assert ray_map["failed"] == []
    assert _thresholds(ray_map) == _thresholds(warm_map, PAIR)
    # resumable across executors: a cell dropped from the Ray map is redone by processes
    kept = ray_map["cells"][1:]
    (tmp_path / "map.json").write_text(json.dumps({**ray_map, "cells": kept}))
    again = compute_map("ten_steps", tmp_path, ablations=PAIR, **SMALL)
    assert _thresholds(again) == _thresholds(warm_map, PAIR)
    assert [c for c in again["cells"] if c in kept] == kept


# Joining a running cluster at its --address: .ci/run starts one (ray start --head) and runs the
# cluster map of docs/pushes.md on it.

"""The bundled humanoid's recorded push thresholds (walker/data/push_thresholds_humanoid.json).

Each record is checked where it stands: the robot survives its push at the recorded force and
falls one resolution above it (runs are deterministic, so two runs re-check a search's answer).
On the record itself, the issue's criteria for the second robot: on the full body its fixed
footsteps (LQG) survive at least 60 % of its own LIPM bound forward and backward, and step
adjustment with step timing at least 100 %.
"""

from __future__ import annotations

import json

import pytest
from sampling import push_overrides

import walker
from walker.paths import DATA_DIR
from walker.push import parse_direction, push_bound

pytestmark = pytest.mark.xdist_group("push_thresholds_humanoid")

RECORD = json.loads((DATA_DIR / "push_thresholds_humanoid.json").read_text())
ALL = [(backend, r) for backend, records in RECORD["thresholds"].items() for r in records]
ABLATIONS = ("feed_forward", "lqg", "lqg_step", "lqg_step_timing")
LQG_FRACTION = 0.6  # of the LIPM bound, at least, with fixed footsteps
TIMING_FRACTION = 1.0  # with step adjustment and step timing


def _record(backend: str, direction: str, ablation: str) -> dict:
    (rec,) = [
        r
        for r in RECORD["thresholds"][backend]
        if r["direction"] == direction and r["ablation"] == ablation
    ]
    return rec


def _survives(rec: dict, force: float, backend: str) -> bool:
    push = push_overrides(force, rec["direction_deg"], rec["push_time_s"], rec["duration_s"])
    scenario = walker.load_scenario(RECORD["scenario"], [*rec["overrides"], *push])
    return walker.run(scenario, backend).status == "ok"


def _id(item) -> str:
    backend, rec = item
    return f"{backend}-{rec['direction']}-{rec['ablation']}"


def test_every_ablation_is_recorded_both_ways_on_both_backends():
    assert RECORD["scenario"] == "humanoid_ten_steps"
    for backend in ("lipm", "mujoco"):
        for direction in ("forward", "backward"):
            for ablation in ABLATIONS:
                rec = _record(backend, direction, ablation)
                assert rec["scenario"] == RECORD["scenario"] and rec["backend"] == backend
                assert rec["command"].startswith("walker threshold humanoid_ten_steps ")


def test_the_bounds_are_the_humanoids_own():
    scenario = walker.load_scenario(RECORD["scenario"])
    robot = scenario.robot_model
    for _, rec in ALL:
        bound = push_bound(scenario, parse_direction(rec["direction"]), 2.5, 0.01)
        assert rec["bound_force_n"] == pytest.approx(bound.force_n, rel=1e-9)
        assert rec["omega_1ps"] == pytest.approx((9.81 / robot.com_height) ** 0.5, rel=1e-9)


@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_the_full_body_meets_the_issues_fractions_of_its_lipm_bound(direction):
    lqg = _record("mujoco", direction, "lqg")
    timing = _record("mujoco", direction, "lqg_step_timing")
    assert lqg["fraction_of_bound"] >= LQG_FRACTION
    assert timing["fraction_of_bound"] >= TIMING_FRACTION
    # each ablation that adds something survives more than the one before it
    forces = [_record("mujoco", direction, a)["max_force_n"] for a in ABLATIONS[1:]]
    assert forces == sorted(forces) and len(set(forces)) == len(forces)
    assert _record("mujoco", direction, "feed_forward")["falls_without_push"]


@pytest.mark.slow
@pytest.mark.parametrize("item", ALL, ids=_id)
def test_the_recorded_bracket_holds(item):
    backend, rec = item
    if rec["max_force_n"] is None:  # feed-forward alone falls before the push
        assert rec["falls_without_push"]
        assert not _survives(rec, 0.0, backend)
        return
    assert _survives(rec, rec["max_force_n"], backend)
    assert not _survives(rec, rec["max_force_n"] + rec["resolution_n"], backend)

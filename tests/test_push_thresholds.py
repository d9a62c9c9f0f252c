"""Recorded push thresholds (walker/data/push_thresholds.json), recomputed and compared.

The lipm records are at 1 N resolution, the full-body (mujoco) ones at 25 N; the recomputation here
runs at a coarser ``test_resolution_n`` (10 N on lipm, 50 N on the full body, where a run costs
about 2 s) and is compared within each record's ``tolerance_n``. Runs are deterministic, so the
bracket test (survive at the record, fall one resolution above it) re-checks each record exactly
with two runs.
"""

from __future__ import annotations

import json
import math

import pytest
from sampling import push_overrides

import walker
from walker.control.lipm import omega_for_height
from walker.paths import DATA_DIR
from walker.push import find_threshold, parse_direction, push_bound
from walker.push.lattice import replay, speculate
from walker.push.map import ABLATIONS

pytestmark = pytest.mark.xdist_group("push_thresholds")  # its fixture once

DATA_FILE = DATA_DIR / "push_thresholds.json"
RECORD = json.loads(DATA_FILE.read_text())
TEST_RESOLUTION_N = RECORD["test_resolution_n"]
# the answer does not depend on it (test_parallel_rounds_give_the_sequential_answer); one job,
# because the suite already keeps both cores busy and a second job's speculative runs are extra
# CPU (10 runs against 8 for the full-body forward search at 100 N)
JOBS = 1
WEAKENED = ["controller.lqr_q=[1,0.01,0]", "controller.lqr_r=100"]
BOUND_TOLERANCE_N = 1e-6  # closed form vs polygon ray casting [N]

ALL_RECORDS = [(b, r) for b, recs in RECORD["thresholds"].items() for r in recs]
# Recomputed by a search: every lipm record. Each full-body record is checked where it stands by
# the bracket test below (survive at the record, fall one resolution above); full-body searches
# are run end to end by tests/test_threshold_cli.py (the CLI's default, forward) and
# tests/test_push_search.py (forked against cold), and a search of each record here would cost
# the suite minutes more. The same holds for the lipm step-timing records: their runs solve up
# to four QPs a tick (two-step lookahead), and their searches would cost a minute; the bracket
# test checks them where they stand.
RECOMPUTED = [(b, r) for b, r in ALL_RECORDS if b == "lipm" and r["ablation"] != "lqg_step_timing"]
ORDER = tuple(ABLATIONS)  # each adds to the one before


def _test_resolution(rec: dict) -> float:
    return rec.get("test_resolution_n", TEST_RESOLUTION_N)


def _slow_on_the_full_body(items):
    return [pytest.param(i, marks=pytest.mark.slow) if i[0] == "mujoco" else i for i in items]


def _id(item) -> str:
    backend, rec = item
    return f"{backend}-{rec['direction']}-{rec['ablation']}"


def _records(backend: str) -> dict[tuple[str, str], dict]:
    return {(r["direction"], r["ablation"]): r for r in RECORD["thresholds"].get(backend, [])}


def _scenario(rec: dict, extra: list[str] | None = None):
    return walker.load_scenario(RECORD["scenario"], [*rec["overrides"], *(extra or [])])


def _survives(rec: dict, force_n: float, backend: str) -> bool:
    """One run with the record's push at ``force_n`` (the scenario has no other push)."""
    push = push_overrides(force_n, rec["direction_deg"], rec["push_time_s"], rec["duration_s"])
    return walker.run(_scenario(rec, push), backend=backend).status == "ok"


@pytest.fixture(scope="module")
def recomputed():
    """Every record recomputed at its test resolution, once per test session."""
    out = {}
    for backend, rec in RECOMPUTED:
        out[(backend, rec["direction"], rec["ablation"])] = find_threshold(
            _scenario(rec),
            rec["direction_deg"],
            time=rec["push_time_s"],
            duration=rec["duration_s"],
            backend=backend,
            resolution=_test_resolution(rec),
            jobs=JOBS,
        )
    return out


# -- the record --------------------------------------------------------------------------------
def test_the_record_names_its_date_command_resolution_and_tolerance():
    assert RECORD["date"] == "2026-12-22"
    assert RECORD["resolution_n"] > 0 and RECORD["tolerance_n"] > 0
    for _, rec in ALL_RECORDS:
        assert rec["command"].startswith("walker threshold ")
        assert rec["tolerance_n"] > 0 and rec["resolution_n"] > 0
    assert {(d, a) for d, a in _records("lipm")} == {
        (d, a) for d in ("forward", "backward") for a in ORDER
    }


@pytest.mark.skipif(
    "mujoco" not in RECORD["thresholds"], reason="no mujoco thresholds recorded yet"
)
def test_mujoco_thresholds_are_recorded_for_the_same_pushes():
    assert {k for k in _records("mujoco")} == {k for k in _records("lipm")}


def test_recorded_thresholds_are_ordered_step_adjustment_above_lqg_above_feed_forward():
    for backend in RECORD["thresholds"]:
        recs = _records(backend)
        for direction in ("forward", "backward"):
            ff = recs[(direction, "feed_forward")]
            lqg = recs[(direction, "lqg")]["max_force_n"]
            step = recs[(direction, "lqg_step")]
            timing = recs[(direction, "lqg_step_timing")]["max_force_n"]
            assert step["max_force_n"] > lqg
            # the fourth ablation survives at least what step adjustment alone does, less one
            # resolution (the rule for an ablation that adds something: docs/pushes.md)
            assert timing >= step["max_force_n"] - step["resolution_n"]
            # On lipm feed-forward walking falls before any push: below every threshold.
            assert ff["falls_without_push"] or ff["max_force_n"] < lqg


@pytest.mark.parametrize("item", _slow_on_the_full_body(ALL_RECORDS), ids=_id)
def test_the_recorded_bracket_holds_survive_at_the_threshold_fall_one_resolution_above(item):
    backend, rec = item
    if rec["max_force_n"] is None:
        assert rec["falls_without_push"]
        assert not _survives(rec, 0.0, backend)
        return
    assert _survives(rec, rec["max_force_n"], backend)
    assert not _survives(rec, rec["max_force_n"] + rec["resolution_n"], backend)


# -- recomputed --------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("item", RECOMPUTED, ids=_id)
def test_recomputed_threshold_is_within_tolerance_of_the_record(recomputed, item):
    backend, rec = item
    r = recomputed[(backend, rec["direction"], rec["ablation"])]
    if rec["max_force_n"] is None:
        assert r.falls_without_push and r.max_force_n is None
        return
    assert abs(r.max_force_n - rec["max_force_n"]) <= rec["tolerance_n"]
    assert r.survived_at_max and r.fell_at_max_plus_resolution
    assert r.bound_force_n == pytest.approx(rec["bound_force_n"], abs=BOUND_TOLERANCE_N + 1e-3)


@pytest.mark.slow
def test_recomputed_thresholds_are_ordered_step_adjustment_above_lqg_above_feed_forward(recomputed):
    for backend in {b for b, _ in RECOMPUTED}:
        for direction in ("forward", "backward"):
            ff = recomputed[(backend, direction, "feed_forward")]
            lqg = recomputed[(backend, direction, "lqg")]
            step = recomputed[(backend, direction, "lqg_step")]
            assert step.max_force_n > lqg.max_force_n
            assert ff.falls_without_push or ff.max_force_n < lqg.max_force_n


@pytest.mark.slow
def test_a_weakened_lqr_falls_outside_the_tolerance_band():
    """The comparison can fail: weak LQR gains move the forward threshold out of the band."""
    rec = _records("lipm")[("forward", "lqg")]
    weak = find_threshold(
        _scenario(rec, WEAKENED),
        "forward",
        time=rec["push_time_s"],
        duration=rec["duration_s"],
        resolution=TEST_RESOLUTION_N,
        jobs=JOBS,
    )
    assert weak.survived_at_max and weak.fell_at_max_plus_resolution
    assert rec["max_force_n"] - weak.max_force_n > rec["tolerance_n"]


# -- the bound (analytic) ----------------------------------------------------------------------
def test_the_fixed_footstep_bound_is_half_the_foot_over_omega_in_force_units():
    s = walker.load_scenario("ten_steps")
    m, omega, dt = s.robot.mass, omega_for_height(s.robot.com_height), 0.01
    half_length, half_width = 0.5 * s.robot.foot_length, 0.5 * s.robot.foot_width
    for direction, jump in (
        ("forward", half_length), ("backward", half_length),
        ("left", half_width), ("right", half_width),
        (45.0, half_width / math.cos(math.radians(45))),  # the ray leaves through the long side
    ):  # fmt: skip
        b = push_bound(s, parse_direction(direction), 2.5, dt)
        assert b.dcm_jump_m == pytest.approx(jump, abs=1e-12)
        assert b.force_n == pytest.approx(m * omega * jump / dt, abs=BOUND_TOLERANCE_N)
    assert push_bound(s, 0.0, 2.5, dt).force_n == pytest.approx(940, abs=1)  # ENGINEERING.md


def test_one_adjusted_step_adds_its_reach_times_exp_minus_omega_time_left():
    s = walker.load_scenario("ten_steps")
    omega = omega_for_height(s.robot.com_height)
    b = push_bound(s, 0.0, 2.5, 0.01)  # mid step 2: lands at t = 3.0 s
    assert b.time_left_s == pytest.approx(0.5)
    reach_x = s.step_adjustment.max_offset[0]
    assert b.dcm_jump_with_step_m == pytest.approx(0.1 + reach_x * math.exp(-omega * 0.5))
    late = push_bound(s, 0.0, 2.95, 0.01)  # inside lock_time: the next step is the one that counts
    assert late.time_left_s == pytest.approx(1.05)


def test_the_bound_uses_the_real_com_height_not_the_controllers():
    low = walker.load_scenario("ten_steps", ["robot.com_height=0.8"])
    b = push_bound(low, 0.0, 2.5, 0.01)
    assert b.omega == pytest.approx(math.sqrt(9.81 / 0.8))


# -- the search --------------------------------------------------------------------------------
def _search(survives, jobs: int, start: int = 10, cap: int = 10_000) -> tuple[int, int, int]:
    """find_threshold's loop over a synthetic outcome: (lo, hi, sims)."""
    outcome: dict[int, bool] = {}
    while queries := speculate(outcome, start, cap, jobs):
        assert len(queries) <= jobs
        outcome.update({k: survives(k) for k in queries})
    _, lo, hi = replay(outcome, start, cap)
    return lo, hi, len(outcome)


@pytest.mark.parametrize(
    "survives",
    [
        lambda k: k <= 931,
        lambda k: k <= 3,
        lambda k: k <= 9_999,
        lambda k: k <= 500 or 700 <= k <= 800,  # not monotonic: the answer still does not vary
    ],
    ids=["931", "below-start", "near-cap", "non-monotonic"],
)
def test_parallel_rounds_give_the_sequential_answer(survives):
    lo1, hi1, _ = _search(survives, 1)
    assert survives(lo1) and not survives(hi1) and hi1 == lo1 + 1
    for jobs in (2, 3, 4, 7):
        lo, hi, _ = _search(survives, jobs)
        assert (lo, hi) == (lo1, hi1)


def test_an_oblique_step_bound_grows_the_polygon_by_the_reach_box_not_just_along_the_ray():
    s = walker.load_scenario("ten_steps")
    omega = omega_for_height(s.robot.com_height)
    b = push_bound(s, 202.5, 2.125, 0.01)
    along_ray = b.dcm_jump_m + b.step_reach_m * math.exp(-omega * b.time_left_s)
    assert b.dcm_jump_with_step_m > along_ray  # the Minkowski sum reaches further obliquely
    for direction in (0.0, 90.0, 180.0, 270.0):  # along the axes the two agree
        a = push_bound(s, direction, 2.125, 0.01)
        expected = a.dcm_jump_m + a.step_reach_m * math.exp(-omega * a.time_left_s)
        assert a.dcm_jump_with_step_m == pytest.approx(expected, abs=1e-12)


def test_the_bound_on_a_turned_stance_foot_is_measured_along_that_foot_s_own_axes():
    """Step 3 of the 90 deg turn in place stands on a foot turned 30 deg: a push along its
    heading meets the toe half a sole length away, one across it the side half a width away."""
    s = walker.load_scenario("turn_in_place_90")
    omega = omega_for_height(s.robot.com_height)
    along = push_bound(s, 30.0, 3.2, 0.01)
    across = push_bound(s, 120.0, 3.2, 0.01)
    assert along.dcm_jump_m == pytest.approx(0.5 * s.robot.foot_length, abs=1e-12)
    assert across.dcm_jump_m == pytest.approx(0.5 * s.robot.foot_width, abs=1e-12)
    assert along.force_n == pytest.approx(s.robot.mass * omega * 0.1 / 0.01, rel=1e-12)

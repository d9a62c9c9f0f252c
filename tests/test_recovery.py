"""A pushed walk stopped once it has recovered: the push searches' outcome, unchanged.

``Walk.run_until_recovered`` ends a survived walk once its true DCM has been back on the plan
(within ``RECOVERY_DCM_M`` in both planes) for ``RECOVERY_STEPS`` step durations. The searches
then count it survived without simulating the rest of the walk. These tests hold it against the
full runs it stands in for.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from walker import load_scenario
from walker.push import find_threshold
from walker.push.executors import simulate_push
from walker.runner import RECOVERY_STEPS, Walk

pytestmark = pytest.mark.xdist_group("test_recovery")

SD = 1.0  # ten_steps' step duration [s]


def test_an_unpushed_walk_has_recovered_its_window_after_it_is_asked():
    walk = Walk(load_scenario("ten_steps"), "lipm")
    assert walk.run_until_recovered(2.5) == pytest.approx(2.5 + RECOVERY_STEPS * SD, abs=1e-12)
    assert not walk.over  # stopped there, the rest of the walk not simulated
    assert walk.time == pytest.approx(2.5 + RECOVERY_STEPS * SD, abs=1e-12)
    # asked for two steps, it has them two steps after
    again = Walk(load_scenario("ten_steps"), "lipm")
    assert again.run_until_recovered(2.5, steps=2) == pytest.approx(4.5, abs=1e-12)
    assert again.time == pytest.approx(4.5, abs=1e-12)


def test_a_walk_never_within_the_tolerance_runs_to_its_end_and_is_not_recovered():
    walk = Walk(load_scenario("ten_steps"), "lipm")
    assert walk.run_until_recovered(2.5, tolerance=0.0) is None
    assert walk.over and walk.time == pytest.approx(15.0)
    assert walk.finish().summary["status"] == "ok"  # it walked: only it never was on the plan


def test_a_walk_that_falls_after_the_push_has_not_recovered():
    scenario = load_scenario("ten_steps", ["pushes.0.time=2.5", "pushes.0.force=[3000, 0, 0]"])
    walk = Walk(scenario, "lipm")
    assert walk.run_until_recovered(2.51) is None
    assert walk.finish().summary["status"] == "fell"


def test_a_recovery_window_broken_by_a_push_starts_again():
    """A second push after the first has died out: the clean ticks before it do not count."""
    first = ["pushes.0.time=2.5", "pushes.0.force=[400, 0, 0]"]
    alone = Walk(load_scenario("ten_steps", first), "lipm").run_until_recovered(2.51)
    # the first push alone: back within the tolerance more than 0.4 s before the second push
    assert alone is not None and alone - RECOVERY_STEPS * SD < 3.3 - 0.4
    second = ["pushes.1.time=3.3", "pushes.1.duration=0.01", "pushes.1.force=[0, 300, 0]"]
    walk = Walk(load_scenario("ten_steps", first + second), "lipm")
    recovered = walk.run_until_recovered(2.51)
    assert recovered is not None and recovered > 3.3 + RECOVERY_STEPS * SD - 0.01


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    direction=st.floats(0.0, 360.0),
    phase=st.floats(0.05, 0.95),
    scale=st.floats(0.6, 1.4),
    adjust=st.booleans(),
)
def test_stopped_at_recovery_a_lipm_push_has_the_outcome_of_its_full_run(
    direction, phase, scale, adjust
):
    """Forces spread about the LIPM bound (what the searches simulate most near a threshold)."""
    sets = ["step_adjustment.enabled=true"] if adjust else []
    scenario = load_scenario("ten_steps", sets)
    a = math.radians(direction)
    sideways = abs(math.sin(a)) > abs(math.cos(a))
    force = scale * (450.0 if sideways else 900.0) * np.array([math.cos(a), math.sin(a), 0.0])
    time = round(2.0 + phase, 3)
    full = simulate_push(scenario, force, time, 0.01, "lipm", recover=False)
    stopped = simulate_push(scenario, force, time, 0.01, "lipm", recover=True)
    assert stopped[0] == full[0]
    if stopped[1] == "recovered":
        assert full[1] == "ok"
    else:  # not recovered: the same run to its end
        assert stopped == full


@pytest.mark.slow
def test_a_full_body_search_stopped_at_recovery_gives_the_full_run_answer():
    scenario = load_scenario("ten_steps")
    kw = {"backend": "mujoco", "resolution": 50.0}
    stopped = find_threshold(scenario, "backward", **kw)
    full = find_threshold(scenario, "backward", recover=False, **kw)
    assert stopped.until_recovered and not full.until_recovered
    assert stopped.max_force_n == full.max_force_n
    assert stopped.status_at_max_plus_resolution == full.status_at_max_plus_resolution
    assert stopped.fall_time_at_max_plus_resolution_s == full.fall_time_at_max_plus_resolution_s


_MAP = json.loads((Path(__file__).parents[1] / "walker/data/push_map_mujoco.json").read_text())
_CELLS = [c for c in _MAP["cells"] if c["ablation"] != "feed_forward"]


@pytest.mark.slow
@settings(
    max_examples=16,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(cell=st.sampled_from(_CELLS), scale=st.floats(0.8, 1.2))
def test_stopped_at_recovery_a_full_body_push_has_the_outcome_of_its_full_run(cell, scale):
    """Pushes about the recorded full-body map's thresholds, where the searches simulate most:
    a walk stopped after its step back on the plan survives its full run, and one that was not
    stopped is that full run (the one-step window: ``Walk.run_until_recovered``). The
    16 derandomized draws are 7 recovered and 9 falls over the three feedback ablations."""
    scenario = load_scenario("ten_steps", [*cell["overrides"]])
    a = math.radians(cell["direction_deg"])
    force = scale * cell["max_force_n"] * np.array([math.cos(a), math.sin(a), 0.0])
    time = cell["push_time_s"]
    full = simulate_push(scenario, force, time, 0.01, "mujoco", recover=False)
    stopped = simulate_push(scenario, force, time, 0.01, "mujoco", recover=True)
    assert stopped[0] == full[0]
    if stopped[1] == "recovered":
        assert full[1] == "ok"
    else:
        assert stopped == full

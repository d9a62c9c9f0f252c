"""A walk forked at a push continues exactly as a run from t = 0 with that push."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from walker import load_scenario, run
from walker.runner import Walk
from walker.scenario import Push

UNTIMED = ("wall_time_s", "realtime_factor")  # the only summary fields a fork may change
FAST = ["gait.steps=4"]  # a 9 s walk


def _push(force_x: float, time: float = 2.5, force_y: float = 0.0) -> Push:
    return Push(time=time, duration=0.01, force=(force_x, force_y, 0.0), point="com")


def _assert_identical(a, b) -> None:
    """Summaries equal but for wall time, and every logged array equal bit for bit."""
    sa = {k: v for k, v in a.summary.items() if k not in UNTIMED}
    sb = {k: v for k, v in b.summary.items() if k not in UNTIMED}
    assert sa == sb, [k for k in sa if sa[k] != sb.get(k)]
    assert a.log.keys() == b.log.keys()
    for key, value in a.log.items():
        other = b.log[key]
        assert value.dtype == other.dtype and value.shape == other.shape, key
        # equal_nan: unfilled slots are NaN in both; array_equal compares the values exactly
        assert np.array_equal(value, other, equal_nan=value.dtype.kind == "f"), key


def _cold(scenario, pushes, backend="lipm"):
    return run(replace(scenario, pushes=(*scenario.pushes, *pushes)), backend)


@pytest.mark.parametrize(
    ("sets", "pushes"),
    [
        (FAST, (_push(300.0),)),  # survives
        (FAST, (_push(2000.0),)),  # falls
        (FAST, (_push(300.0, time=2.5023),)),  # starts inside a control tick
        (FAST, (_push(200.0), _push(-150.0, time=3.1, force_y=80.0))),  # two pushes
        (["gait.steps=4", "noise.std=0.02"], (_push(300.0),)),  # measurement noise
        (
            [*FAST, "step_adjustment.enabled=true", "step_adjustment.timing=true"],
            (_push(900.0),),
        ),  # step timing: the fork re-times the steps after the push
    ],
)
def test_a_forked_lipm_walk_equals_a_run_from_zero_with_the_same_pushes(sets, pushes):
    scenario = load_scenario("ten_steps", sets)
    walk = Walk(scenario, "lipm")
    walk.run_until(2.5)
    assert walk.time == pytest.approx(2.5) and not walk.over
    _assert_identical(walk.fork(pushes).finish(), _cold(scenario, pushes))


def test_forking_leaves_the_snapshot_as_it_was_so_it_can_be_forked_again():
    scenario = load_scenario("ten_steps", FAST)
    walk = Walk(scenario, "lipm")
    walk.run_until(2.5)
    first = walk.fork((_push(2000.0),)).finish()  # a fall: the fork's state moved a long way
    assert first.fell
    _assert_identical(walk.fork((_push(300.0),)).finish(), _cold(scenario, (_push(300.0),)))
    _assert_identical(walk.finish(), run(scenario, "lipm"))  # and the snapshot itself, unpushed


def test_a_walk_that_fell_before_the_fork_point_forks_to_the_same_fall():
    scenario = load_scenario("ten_steps", [*FAST, "controller.feedback=false"])
    walk = Walk(scenario, "lipm")
    walk.run_until(8.0)
    assert walk.over and walk.time < 8.0  # open loop, the LIPM falls early
    late = (_push(100.0, time=8.0),)
    forked = walk.fork(late).finish()
    assert forked.fell
    _assert_identical(forked, _cold(scenario, late))


def test_a_push_before_the_walks_time_is_refused():
    walk = Walk(load_scenario("ten_steps", FAST), "lipm")
    walk.run_until(2.5)
    with pytest.raises(ValueError, match="t = 2.4"):
        walk.fork((_push(100.0, time=2.4),))


def test_a_forked_full_body_walk_equals_a_run_from_zero_with_the_same_push():
    """MuJoCo's model and data, the stabilizer and the Pinocchio IK's views are in the fork."""
    scenario = load_scenario("ten_steps", ["gait.steps=3"])
    walk = Walk(scenario, "mujoco")
    walk.run_until(2.5)
    pushes = (_push(600.0),)
    _assert_identical(walk.fork(pushes).finish(), _cold(scenario, pushes, "mujoco"))

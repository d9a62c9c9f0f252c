"""A swing the leg cannot reach is refused before the run, as the whole-body IK finds it.

Found by sampling the envelope (session 19, seeds 7 and 8: 79 of 80 accepted gaits walked): SD
1.71 s, 0.32 s of double support, SL 0.28 m, step_lateral 0.08 m, SW 0.19 m, swing height 0.03 m
fell at 2.62 s. The swing foot is over its landing point 80 % of the way through the swing and
then only comes down, while the COM of a slow step is still near the stance foot: the first swing
asked the leg for 0.902 m from hip to ankle, more than its 0.9 m with the knee straight. The
loader checked the legs only where the support changes; it checks the swing along its planned
path as well now (``walker.feasibility._swing_extensions``), and the IK is the judge here: along
the refused gait's plan it cannot place the swing sole, along an accepted gait near the limit it
can, every tick.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from walker.control.controller import reference_planner
from walker.errors import ScenarioError
from walker.feasibility import _swing_extensions, leg_geometry
from walker.kinematics.whole_body import CommandKinematics
from walker.scenario import _check, load_scenario

REFUSED = dict(steps=3, step_length=0.28, step_lateral=0.08, step_width=0.19, step_duration=1.71,
               double_support_duration=0.32, swing_height=0.03)  # fmt: skip
# the accepted sampled gait that comes nearest the reach (0.8913 m against 0.8930 m); it walks
NEAR = dict(steps=11, step_length=0.27, step_lateral=0.07, step_width=0.17, step_duration=0.6,
            double_support_duration=0.23, swing_height=0.03)  # fmt: skip
IK_MISS_M = 1e-3  # [m] a sole target the one-iteration-a-tick IK leaves further off is not reached
ROBOT = load_scenario("ten_steps").robot_model


def _scenario(gait: dict):
    base = load_scenario("ten_steps")  # replace() builds it without the loader's checks
    return replace(base, gait=replace(base.gait, **gait))


def _ik_foot_misses(s) -> np.ndarray:
    """The IK's sole error along the plan, one warm-started iteration a tick, as the stabilizer
    and the momentum preview track it."""
    plan = reference_planner(s).plan(s.footstep_plan())
    kinematics = CommandKinematics(ROBOT)
    kinematics.stance(plan.left_foot[0], plan.right_foot[0])
    kinematics.reset()
    n = plan.time.size
    misses = np.empty(n)
    for k in range(n):
        kinematics.track(plan.com[min(k + 1, n - 1)], plan.left_foot[k], plan.right_foot[k])
        misses[k] = kinematics.last.foot_error_m
    return misses


def test_the_slow_long_diagonal_step_is_refused_naming_the_step_length():
    with pytest.raises(ScenarioError) as info:
        _check(_scenario(REFUSED), "hand")
    msg = str(info.value)
    assert "field 'gait.step_length'" in msg and "swing beyond the leg's reach" in msg
    assert "at t = 2.845 s (step 1)" in msg and "0.902 m" in msg and "0.893 m" in msg


def test_the_ik_cannot_reach_the_refused_swing_and_reaches_the_accepted_one_every_tick():
    s = _scenario(REFUSED)
    plan = reference_planner(s).plan(s.footstep_plan())
    extension, _, side, time, _ = _swing_extensions(plan, ROBOT)
    leg = leg_geometry(ROBOT, side)
    assert extension > leg.thigh + leg.shank > leg.reach  # past the straight leg
    misses = _ik_foot_misses(s)
    at = int(np.searchsorted(plan.time, time))
    assert misses[at] > IK_MISS_M  # the IK leaves the sole short where the check says
    near = _scenario(NEAR)
    near_plan = reference_planner(near).plan(near.footstep_plan())
    assert _swing_extensions(near_plan, ROBOT)[0] <= leg.reach
    load_scenario("ten_steps", [f"gait.{k}={v}" for k, v in NEAR.items()])  # accepted
    assert _ik_foot_misses(near).max() < IK_MISS_M


def test_a_higher_swing_needs_less_leg_and_a_quicker_step_lets_the_com_keep_up():
    def plan(gait: dict):
        s = _scenario(gait)
        return reference_planner(s).plan(s.footstep_plan())

    base = _swing_extensions(plan(REFUSED), ROBOT)[0]
    higher = _swing_extensions(plan({**REFUSED, "swing_height": 0.12}), ROBOT)[0]
    quicker = _swing_extensions(plan({**REFUSED, "step_duration": 1.0}), ROBOT)[0]
    assert higher < base and quicker < base

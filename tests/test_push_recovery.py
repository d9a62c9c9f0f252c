"""Push recovery from every side, sampled: step timing with the two-step lookahead catches a 10 ms
push of the fixed-footstep LIPM bound's size in any direction at any time of a step (lipm).

The bound (``walker.push.bound``) is the largest push the ankles can absorb with the footsteps
fixed; beyond it only stepping helps, so surviving it everywhere is what step adjustment must add.
Toward the stance side the swing foot may not cross, and early in the step the catching step is
the one after it: the cases the reach box about the stance foot and the lookahead exist for.
"""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sampling import push_overrides

import walker
from walker.push.bound import push_bound

# ten_steps shortened to 4 steps (2 after the push, as the test map): step 2 stands on the left
# foot from t = 2 s to 3 s (no double support); a push up to lock_time before touch-down
WALK = ["gait.steps=4", "step_adjustment.enabled=true", "step_adjustment.timing=true"]
STEP_2 = (2.0, 2.9)
SETTINGS = settings(max_examples=12, deadline=None, derandomize=True)


@pytest.mark.slow
@SETTINGS
@given(
    direction=st.floats(0.0, 360.0, exclude_max=True),
    time=st.floats(*STEP_2),
)
def test_with_timing_a_push_of_the_fixed_footstep_bound_is_survived_from_any_side(direction, time):
    base = walker.load_scenario("ten_steps", WALK)
    force = push_bound(base, direction, time, 0.01).force_n
    push = push_overrides(force, direction, time)
    r = walker.run(walker.load_scenario("ten_steps", [*WALK, *push]), backend="lipm")
    assert r.status == "ok", (direction, time, force, r.summary.get("fall_time_s"))

"""Pushes on sampled gaits: on any accepted envelope gait, the full body with the full controller
(LQG, step adjustment and timing) survives a 10 ms push of half the fixed-footstep LIPM bound,
from any side, at any time of its third step's single support.

The push records are for ``ten_steps``; this is their neighbourhood across the envelope
(docs/pushes.md): the thresholds of 47 sampled gait and push pairs are 0.67 to 3.97 times their
bound. The least are pushes toward the stance side on slow gaits (SD 1.4 s and more,
0.67-1.25), where the swing foot lands too late to help and the ankle holds the DCM alone, with
the ZMP 1 cm inside the 4.75 cm the bound counts. Half the bound is below every one of those
thresholds; survival is not monotone in the force, though (docs/pushes.md), so a fall below a
threshold would fail here too, as it should. Six steps each, so that three follow the push.
Gaits the loader refuses are bad input (``tests/test_envelope.py``), not counted here.
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from sampling import envelope_gaits, push_overrides, walk_settings

from walker.envelope import gait_overrides
from walker.errors import ScenarioError
from walker.push.bound import push_bound
from walker.runner import run
from walker.scenario import load_scenario

EXAMPLES = 12  # accepted gaits, each walked once with its push
FRACTION = 0.5  # of the fixed-footstep bound
STEPS = 6
FULL_CONTROLLER = ("step_adjustment.enabled=true", "step_adjustment.timing=true")
TICK = 0.005  # [s] pushes start on a control tick


@pytest.mark.slow
@walk_settings(EXAMPLES)
@given(
    gait=envelope_gaits(),
    direction=st.floats(0.0, 360.0, exclude_max=True),
    phase=st.floats(0.1, 0.9),
)
def test_half_the_bound_is_survived_on_any_accepted_gait_from_any_side(gait, direction, phase):
    overrides = [*gait_overrides({**gait, "steps": STEPS}), *FULL_CONTROLLER]
    try:
        base = load_scenario("ten_steps", overrides)
    except ScenarioError:
        assume(False)
    sd, dsd = base.gait.step_duration, base.gait.double_support_duration
    time = round((2.0 * sd + phase * (sd - dsd)) / TICK) * TICK  # in step 3's single support
    force = FRACTION * push_bound(base, direction, time, 0.01).force_n
    push = push_overrides(force, direction, time)
    s = run(load_scenario("ten_steps", [*overrides, *push]), backend="mujoco").summary
    assert s["status"] == "ok", (direction, time, force, s["fall_time_s"], s["failure_reason"])

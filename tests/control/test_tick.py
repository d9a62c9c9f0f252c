"""The compiled tick (``walker.control.tick``, ``tick_kernels``) against the NumPy units it stands
for: the same commands to the bit, through the filters' transient and steady state, clipped and
unclipped demands, the momentum feed-forward's fade, a momentum preview and step adjustment."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import walker
from walker.control import Command, Measurement, SupportPolygon, WalkingController, foot_corners
from walker.control import tick_kernels as tk
from walker.jit import jit_enabled

TICKS = 700  # past the filters' transient (about 190 ticks) into their steady state
# DCM errors that cross the feed-forward's fade (0.15 to 0.3 of a 0.2 m sole: 30 to 60 mm)
ERROR_SCALE_M = 0.03


def _bits(value) -> bytes:
    return np.asarray(value, dtype=float).tobytes()


def _measurements(ctrl: WalkingController, rng: np.random.Generator):
    """Measurements about the nominal plan: noise, a push-like excursion (the demand leaves the
    soles, the DCM error crosses the fade), measured ZMPs and momentum offsets."""
    plan = ctrl.nominal_plan
    for tick in range(TICKS):
        row = min(tick, plan.time.size - 1)
        # a push's excursion: a DCM error that grows through the fade and back over 100 ticks
        excursion = max(0.0, 1.0 - abs(tick - 350) / 50.0) * ERROR_SCALE_M * np.array([2.0, 1.0])
        bump = excursion + 0.003 * rng.standard_normal(2)
        yield Measurement(
            com=plan.com[row] + 0.002 * rng.standard_normal(2),
            dcm=plan.dcm[row] + bump,
            zmp=plan.zmp[row] + 0.01 * rng.standard_normal(2),
            zmp_offset=0.005 * rng.standard_normal(2),
            zmp_offset_expected=0.02 * rng.standard_normal(2) if tick % 3 else None,
        )


@pytest.mark.parametrize(
    "sets",
    [[], ["step_adjustment.enabled=true"], ["controller.feedback=false"],
     ["controller.kalman_input='desired'", "controller.integrator=false"]],
)  # fmt: skip
@pytest.mark.parametrize("preview", [False, True])
def test_the_compiled_tick_commands_what_the_numpy_tick_commands_to_the_bit(
    sets, preview, monkeypatch
):
    import walker.control.tick as tick_module

    faded = []  # the DCM errors the kernel asked the fade of (NEED_FADE)
    fade_out = tick_module.fade_out
    monkeypatch.setattr(tick_module, "fade_out", lambda e, *a: faded.append(e) or fade_out(e, *a))
    scenario = walker.load_scenario("ten_steps", ["gait.steps=3", *sets])
    numpy_ctrl = WalkingController(scenario)
    compiled = WalkingController(scenario, compiled=True)
    if preview:
        offsets = 0.01 * np.sin(np.arange(numpy_ctrl.n_ticks)[:, None] * [0.05, 0.08])
        numpy_ctrl.set_momentum_preview(offsets)
        compiled.set_momentum_preview(offsets)
    fields = [f.name for f in dataclasses.fields(Command)]
    outside = 0
    for tick, m in enumerate(_measurements(numpy_ctrl, np.random.default_rng(7))):
        want, got = numpy_ctrl.update(tick, m), compiled.update(tick, m)
        for name in fields:
            assert _bits(getattr(got, name)) == _bits(getattr(want, name)), (tick, name)
        outside += want.demand_outside_support
    assert compiled.estimator.steady == [True, True]  # the kernel's steady step ran
    if not sets:  # both the clip and the plain demand were taken, and the fade asked
        assert 0 < outside < TICKS and faded
    np.testing.assert_array_equal(compiled.tracker.integral, numpy_ctrl.tracker.integral)
    if jit_enabled():  # one compiled signature for every case
        assert len(tk.control_tick.signatures) <= 1


def test_a_demand_near_an_edge_is_asked_back():
    """Near an edge the kernel asks (NEED_CONTAINS) instead of rounding the decision another way
    than SupportPolygon.contains would (the fade's and the clip's questions: the test above)."""
    poly = SupportPolygon.from_points(foot_corners(np.zeros(2), 0.2, 0.1))
    edges = poly.edge_rows
    assert tk._contains(edges, 0.1, 0.0) == -1  # on the edge x = 0.1
    assert tk._contains(edges, 0.1 + 1e-6, 0.0) == 0
    assert tk._contains(edges, 0.05, 0.02) == 1


def test_the_compiled_tick_follows_early_touch_downs_as_the_numpy_tick_does():
    """The compiled tick takes a tick's phase from what its phase's ticks share, and asks
    ``ctrl._phase`` only at a phase's first tick and in its touch-down window: with the swing
    foot loaded in that window (each step lands early), both ticks detect the same touch-downs,
    re-time the same phases and command the same floats, with and without a momentum preview."""
    scenario = walker.load_scenario("ten_steps", ["gait.steps=4"])
    numpy_ctrl = WalkingController(scenario)
    compiled = WalkingController(scenario, compiled=True)
    offsets = 0.01 * np.sin(np.arange(numpy_ctrl.n_ticks)[:, None] * [0.05, 0.08])
    numpy_ctrl.set_momentum_preview(offsets)
    compiled.set_momentum_preview(offsets)
    assert numpy_ctrl.touchdown.load > 0.0
    plan, weight = numpy_ctrl.nominal_plan, scenario.robot.mass * 9.81
    fields = [f.name for f in dataclasses.fields(Command)]
    rng = np.random.default_rng(3)
    for tick in range(numpy_ctrl.n_ticks - 60):  # the walk shortened by its cut steps
        row = min(tick, plan.time.size - 1)
        phase = numpy_ctrl.schedule.phase(tick)
        early = numpy_ctrl.schedule.land_tick(phase) - tick if 1 <= phase <= 4 else 0
        force = np.full(2, weight)  # both soles loaded: the swing one has landed when asked
        # loaded 40-60 ms before its planned touch-down (the window is 100 ms, on time 30 ms)
        if not 8 <= early <= 12:  # else the swing foot is in the air
            side = int(numpy_ctrl.footsteps.swing_side[phase - 1]) if 1 <= phase <= 4 else 0
            if side:
                force[0 if side == 1 else 1] = 0.0
        m = Measurement(
            com=plan.com[row] + 0.001 * rng.standard_normal(2),
            dcm=plan.dcm[row] + 0.001 * rng.standard_normal(2),
            zmp=plan.zmp[row],
            zmp_offset=np.zeros(2),
            foot_force=force,
        )
        want, got = numpy_ctrl.update(tick, m), compiled.update(tick, m)
        for name in fields:
            assert _bits(getattr(got, name)) == _bits(getattr(want, name)), (tick, name)
    assert len(numpy_ctrl.touchdowns) >= 3  # the steps were cut short
    assert compiled.touchdowns == numpy_ctrl.touchdowns
    assert compiled.schedule.starts_list == numpy_ctrl.schedule.starts_list


def test_most_ticks_are_one_kernel_call_and_a_copy_mid_walk_commands_the_same():
    """Past the filters' transient, a tick inside its phase on sampled rows is the kernel's
    FAST call alone (``ControlTick._update`` runs at phase starts, new pieces of the plan, new
    polygons); a deep copy of the controller (a forked walk) taken mid-walk goes on with the
    same commands as the original and as the NumPy controller, bit for bit."""
    import copy

    from walker.control.tick import ControlTick

    scenario = walker.load_scenario("ten_steps", ["gait.steps=3"])
    numpy_ctrl = WalkingController(scenario)
    compiled = WalkingController(scenario, compiled=True)
    offsets = 0.01 * np.sin(np.arange(numpy_ctrl.n_ticks)[:, None] * [0.05, 0.08])
    for ctrl in (numpy_ctrl, compiled):
        ctrl.set_momentum_preview(offsets)
    fields = [f.name for f in dataclasses.fields(Command)]
    slow = []
    original = ControlTick._update
    twin = None
    try:
        ControlTick._update = lambda self, ctrl, tick, *a: (
            slow.append(tick) or original(self, ctrl, tick, *a)
        )
        for tick, m in enumerate(_measurements(numpy_ctrl, np.random.default_rng(11))):
            if tick == 420:
                twin = copy.deepcopy(compiled)
            want, got = numpy_ctrl.update(tick, m), compiled.update(tick, m)
            same = twin.update(tick, m) if twin is not None else got
            for name in fields:
                assert _bits(getattr(got, name)) == _bits(getattr(want, name)), (tick, name)
                assert _bits(getattr(same, name)) == _bits(getattr(want, name)), (tick, name)
    finally:
        ControlTick._update = original
    steady = [t for t in slow if t > 250]  # past the transient
    assert len(steady) < 0.2 * (TICKS - 250)


def test_a_done_tick_s_code_is_its_outside_state_and_swing_side():
    for outside in (False, True):
        for state in range(4):
            for side in (-1, 0, 1):
                code = int(outside) + 2 * state + 8 * (side + 1)
                assert 0 <= code < tk.ESTIMATED
                assert tk.decode(code) == (outside, state, side)

"""The momentum preview: the COM and DCM references planned for the ZMP offset the walk's own
motion will make (``controller.momentum_preview``), against the LIPM's analytic solution."""

import math

import numpy as np
import pytest

from walker import load_scenario
from walker.control import Measurement, WalkingController

EXACT = 1e-12  # [m] a few roundings of the recursions
SHORT = ["gait.steps=2", "simulation.settle_time=0.5"]


def _controller(gain: float = 1.0, extra=()) -> WalkingController:
    return WalkingController(
        load_scenario("ten_steps", [*SHORT, f"controller.momentum_preview={gain}", *extra])
    )


def _pulse(n: int, first: int, last: int, value) -> np.ndarray:
    offsets = np.zeros((n, 2))
    offsets[first:last] = value
    return offsets


def test_the_dcm_shift_is_the_lipms_bounded_response_to_the_offset():
    """For an offset o0 held over ticks [k1, k2) (piecewise constant, so the recursion is exact),
    d' = omega (d + o) has the bounded solution d(t) = -o0 (exp(-omega (t1 - t)) -
    exp(-omega (t2 - t))) before the pulse, -o0 (1 - exp(-omega (t2 - t))) within it and 0 after
    it; the COM's shift e' = omega (d - e) starts at 0."""
    ctrl = _controller()
    n = ctrl.nominal_plan.zmp.shape[0]
    k1, k2, o0 = 100, 180, np.array([0.2, -0.05])
    ctrl.set_momentum_preview(_pulse(n, k1, k2, o0))
    w, dt = ctrl.omega, ctrl.dt
    shift = ctrl._preview
    for k in (0, 50, 99, 100, 140, 179, 180, 250):
        t, t1, t2 = k * dt, k1 * dt, k2 * dt
        if k < k1:
            want = -o0 * (math.exp(-w * (t1 - t)) - math.exp(-w * (t2 - t)))
        elif k < k2:
            want = -o0 * (1.0 - math.exp(-w * (t2 - t)))
        else:
            want = np.zeros(2)
        np.testing.assert_allclose(shift[k, :, 1], want, atol=EXACT)
    assert np.all(shift[0, :, 0] == 0.0)
    # e' = omega (d - e): the exact one-tick solution for d held over the tick
    a = math.exp(-w * dt)
    np.testing.assert_allclose(
        shift[1:, :, 0], a * shift[:-1, :, 0] + (1 - a) * shift[:-1, :, 1], atol=EXACT
    )


def test_a_constant_offset_shifts_the_dcm_by_minus_that_offset():
    """Held to the end, the CMP is the ZMP less o: the shift that stays put is d = -o
    (d' = omega (d + o) = 0), reached backward from the end as -o (1 - exp(-omega (T - t))), and
    the COM's shift converges to it."""
    ctrl = _controller()
    n = ctrl.nominal_plan.zmp.shape[0]
    o0 = np.array([0.03, 0.01])
    ctrl.set_momentum_preview(np.tile(o0, (n, 1)))
    k = n // 2
    np.testing.assert_allclose(
        ctrl._preview[k, :, 1],
        -o0 * (1 - math.exp(-ctrl.omega * (n - 1 - k) * ctrl.dt)),
        atol=EXACT,
    )
    assert n * ctrl.dt > 3.0  # the middle is 1.5 s (4.7 time constants) from either end
    np.testing.assert_allclose(ctrl._preview[k, :, 0], -o0, rtol=0.01)


def test_the_gain_scales_the_shift():
    n = _controller().nominal_plan.zmp.shape[0]
    offsets = _pulse(n, 100, 180, [0.2, -0.05])
    full, half = _controller(1.0), _controller(0.5)
    full.set_momentum_preview(offsets)
    half.set_momentum_preview(offsets)
    np.testing.assert_allclose(half._preview, 0.5 * full._preview, atol=EXACT)


def _run(ctrl: WalkingController, ticks: int, expected=None):
    start = ctrl.footsteps.support(0)
    out = []
    for tick in range(ticks):
        m = Measurement(start.copy(), start.copy(), start.copy(), np.zeros(2), expected)
        out.append(ctrl.update(tick, m))
    return out


def test_a_zero_preview_changes_no_bit_of_any_command():
    plain, zero = _controller(), _controller()
    zero.set_momentum_preview(np.zeros((zero.nominal_plan.zmp.shape[0], 2)))
    for a, b in zip(
        _run(plain, 60, np.array([0.01, 0.0])), _run(zero, 60, np.array([0.01, 0.0])), strict=True
    ):
        for field in ("zmp_demand", "zmp_desired", "com_desired", "com_reference", "dcm_reference"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_the_references_carry_the_shift_and_the_lqg_tracks_them():
    """Each command's references are the plan's plus the shift of its tick, which the command
    reports; the feed-forward gets only the offset that was not planned for."""
    extra = ["controller.feedback=false"]
    ctrl, plain = _controller(extra=extra), _controller(extra=extra)
    n = ctrl.nominal_plan.zmp.shape[0]
    ctrl.set_momentum_preview(_pulse(n, 0, n, [0.02, 0.0]))
    expected = np.array([0.02, 0.0])  # all of it planned for
    assert ctrl.scenario.controller.momentum_feedforward > 0  # else the last check is idle
    for tick, (c, p) in enumerate(
        zip(_run(ctrl, 40, expected), _run(plain, 40, expected), strict=True)
    ):
        np.testing.assert_array_equal(c.dcm_preview, ctrl._preview[tick, :, 1])
        np.testing.assert_allclose(c.dcm_reference, p.dcm_reference + c.dcm_preview, atol=EXACT)
        np.testing.assert_allclose(
            c.com_reference, p.com_reference + ctrl._preview[tick, :, 0], atol=EXACT
        )
        # no feed-forward of what was planned for: the demand is the plan's ZMP; the plain
        # controller's carries half the offset
        np.testing.assert_allclose(c.zmp_demand, c.zmp_reference, atol=EXACT)
        np.testing.assert_allclose(p.zmp_demand, p.zmp_reference + 0.5 * expected, atol=EXACT)


def test_a_phase_that_starts_early_reads_the_shift_of_its_own_start():
    """The shift is indexed by the time into the phase: after a touch-down that ends a single
    support 10 ticks early, the next phase's first tick reads the nominal phase start's shift."""
    ctrl = _controller()
    n = ctrl.nominal_plan.zmp.shape[0]
    ctrl.set_momentum_preview(_pulse(n, 0, n, [0.01, 0.0]) * np.arange(n)[:, None] / n)
    nominal = list(ctrl._preview_starts)
    early = list(nominal)
    for p in range(2, len(early)):
        early[p] -= 10
    ctrl._set_starts(np.array(early))
    assert ctrl._nominal_tick(early[2], 2) == nominal[2]
    assert ctrl._nominal_tick(early[2] + 7, 2) == nominal[2] + 7
    # a phase made longer (step timing) holds its last nominal tick
    assert ctrl._nominal_tick(early[1] + 10_000, 1) == nominal[2] - 1


def test_the_lipm_backend_has_nothing_to_preview():
    import walker

    s = load_scenario("ten_steps", [*SHORT, "controller.momentum_preview=1.0"])
    r = walker.run(s, backend="lipm")
    assert np.all(r.log["dcm_preview"] == 0.0)
    assert r.summary["rms_dcm_preview_m"] == {"x": 0.0, "y": 0.0}


@pytest.mark.parametrize("bad", ["-0.1", "1.5", "nan"])
def test_a_preview_gain_outside_zero_to_one_is_refused_naming_it(bad):
    from walker.errors import ScenarioError

    with pytest.raises(ScenarioError, match="controller.momentum_preview"):
        load_scenario("ten_steps", [f"controller.momentum_preview={bad}"])


def _shift_on_arrays(offsets: np.ndarray, omega: float, dt: float) -> np.ndarray:
    """The shifts' recursions written on the arrays' rows, as the plain statement of them."""
    n, a = offsets.shape[0], math.exp(-omega * dt)
    shift = np.zeros((n, 2, 2))
    for k in range(n - 2, -1, -1):
        shift[k, :, 1] = a * shift[k + 1, :, 1] - (1.0 - a) * offsets[k]
    for k in range(n - 1):
        shift[k + 1, :, 0] = a * shift[k, :, 0] + (1.0 - a) * shift[k, :, 1]
    return shift


@pytest.mark.parametrize("n", [0, 1, 2, 700])
def test_the_shift_in_floats_is_the_recursion_on_the_arrays_bit_for_bit(n):
    from walker.control.tracker import MomentumPreview

    offsets = np.random.default_rng(n).normal(scale=0.1, size=(n, 2))
    preview = MomentumPreview(offsets, 3.3, 0.005, [0])
    assert preview.shift.tobytes() == _shift_on_arrays(offsets, 3.3, 0.005).tobytes()


@pytest.mark.parametrize("n", [0, 1, 2, 3000])
def test_the_compiled_shifts_are_the_python_floats_bit_for_bit(n):
    """``tick_kernels.preview_shifts`` (compiled, and its interpreted self) against the shifts in
    Python floats, on offsets of a walk's size and on the edge cases."""
    from walker.control.tick_kernels import preview_shifts
    from walker.control.tracker import MomentumPreview

    offsets = np.random.default_rng(100 + n).normal(scale=0.02, size=(n, 2))
    plain = MomentumPreview(offsets, 3.3, 0.005, [0])
    compiled = MomentumPreview(offsets, 3.3, 0.005, [0], compiled=True)
    assert compiled.shift.tobytes() == plain.shift.tobytes()
    assert compiled.offset.tobytes() == plain.offset.tobytes()
    a = math.exp(-3.3 * 0.005)
    shift = np.zeros((n, 2, 2))
    getattr(preview_shifts, "py_func", preview_shifts)(offsets, a, 1.0 - a, shift)
    assert shift.tobytes() == plain.shift.tobytes()

"""A lazy plan (the controller's re-plans) samples its rows when asked, bit for bit as an eager
plan does, and leaves the rows nobody asked for as NaN so that a missed ``ensure`` shows."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.control.lipm import omega_for_height
from walker.planning import ReferencePlanner, plan_footsteps, solve_com_phase, zmp_segments
from walker.planning.com import solve_com_phases
from walker.planning.reference import SwingState

OMEGA = omega_for_height(1.0)
DT = 0.005
FLOAT_ROWS = (
    "zmp", "com", "com_velocity", "dcm", "left_foot", "right_foot", "left_foot_velocity",
    "right_foot_velocity", "left_yaw", "right_yaw", "state",
)  # fmt: skip
ALL_ROWS = (*FLOAT_ROWS, "time", "phase", "swing_side")


@st.composite
def _windows(draw):
    steps = draw(st.integers(1, 6))
    dsd = draw(st.sampled_from([0.0, 0.2]))
    fs = plan_footsteps(
        steps,
        draw(st.floats(-0.2, 0.3)),
        draw(st.floats(-0.05, 0.05)),
        draw(st.floats(0.1, 0.2)),
        turn=draw(st.sampled_from([0.0, 0.3])),
    )
    first = draw(st.integers(0, fs.phases - 1))
    extra = np.array(draw(st.lists(st.integers(-40, 40), min_size=steps, max_size=steps)))
    com_start = np.array([draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05))])
    swing = None
    if 1 <= first <= steps and draw(st.booleans()):
        t = first * 1.0 + int(extra[: first - 1].sum()) * DT + draw(st.floats(0.0, 0.5))
        swing = SwingState(
            t,
            np.array([draw(st.floats(-0.1, 0.5)), draw(st.floats(-0.2, 0.2)), 0.03]),
            np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), draw(st.floats(-0.5, 0.5))]),
            from_state=draw(st.booleans()),
        )
    order = draw(st.randoms(use_true_random=False))
    return dsd, fs, first, first + draw(st.integers(0, 3)), com_start, swing, extra, order


def _eager_lazy_and_rows(window):
    """The window's eager plan, its lazy plan (nothing sampled) and the rows in a drawn order."""
    dsd, fs, first, last, com_start, swing, extra, order = window
    args = (fs, first, last, com_start, swing, extra)
    eager = ReferencePlanner(OMEGA, 1.0, dsd, 0.05, DT, 1.0).plan(*args)
    lazy = ReferencePlanner(OMEGA, 1.0, dsd, 0.05, DT, 1.0).plan(*args, lazy=True)
    rows = list(range(lazy.time.size))
    order.shuffle(rows)
    return eager, lazy, rows


@settings(max_examples=60, deadline=None, derandomize=True)
@given(_windows())
def test_a_lazy_plan_sampled_in_any_order_is_the_eager_plan_to_the_bit(window):
    eager, lazy, rows = _eager_lazy_and_rows(window)
    for row in rows:
        lazy.ensure(row)
    for name in ALL_ROWS:
        np.testing.assert_array_equal(getattr(lazy, name), getattr(eager, name), err_msg=name)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(_windows())
def test_a_lazy_plan_s_com_at_a_row_is_the_eager_plan_s_without_sampling_it(window):
    eager, lazy, rows = _eager_lazy_and_rows(window)
    for row in rows[:20]:
        sampled = lazy._filler is None or lazy._filler.sampled(row)
        assert lazy.com_at(row).tobytes() == eager.com[row].tobytes(), row
        if not sampled and lazy.phase[row] <= lazy.last_phase:  # asked, not sampled
            assert np.isnan(lazy.com[row]).all(), row


@settings(max_examples=30, deadline=None, derandomize=True)
@given(_windows())
def test_the_rows_a_lazy_plan_remembers_as_sampled_are_sampled_and_hold_the_row(window):
    """``ensure``'s early return rests on ``_sampled_rows``: after each call it holds the row
    asked for, and every row in it is sampled (none NaN) as the eager plan has it."""
    eager, lazy, rows = _eager_lazy_and_rows(window)
    for row in rows[:40]:
        lazy.ensure(row)
        if lazy._filler is None:  # every row sampled: ensure returns at once
            np.testing.assert_array_equal(lazy.com, eager.com)
            continue
        begin, end = lazy._sampled_rows
        assert begin <= row < end <= lazy.time.size, (row, begin, end)
        np.testing.assert_array_equal(lazy.com[begin:end], eager.com[begin:end])


def test_rows_a_lazy_plan_was_not_asked_for_are_nan():
    fs = plan_footsteps(6, 0.2, 0.0, 0.1)
    plan = ReferencePlanner(OMEGA, 1.0, 0.0, 0.05, DT, 1.0).plan(fs, 1, 4, lazy=True)
    plan.ensure(250)
    for name in FLOAT_ROWS:
        rows = getattr(plan, name)
        assert not np.isnan(rows[250]).any(), name
        assert np.isnan(rows[0]).all() and np.isnan(rows[-1]).all(), name
    eager = ReferencePlanner(OMEGA, 1.0, 0.0, 0.05, DT, 1.0).plan(fs, 1, 4)
    for name in FLOAT_ROWS:
        np.testing.assert_array_equal(getattr(plan, name)[250], getattr(eager, name)[250])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    st.sampled_from([0.0, 0.1, 0.2, 0.4]),  # the double support: no segment shorter than a tick
    st.lists(st.floats(-0.3, 1.3), min_size=1, max_size=30),
    st.floats(-0.2, 0.2),
)
def test_a_com_phase_gives_each_time_the_same_bits_alone_or_among_others(dsd, taus, x0):
    support, nxt = np.array([0.1, -0.05]), np.array([0.3, 0.05])
    segs = zmp_segments(support, nxt, 1.0 - dsd, dsd)
    phase = solve_com_phase(2.0, segs, np.array([x0, 0.0]), np.array([0.2, 0.01]), OMEGA)
    times = 2.0 + np.array(taus)
    together = phase.evaluate(times)
    for i, t in enumerate(times):
        alone = phase.evaluate(np.array([t]))
        for a, b in zip(alone, together, strict=True):
            np.testing.assert_array_equal(a[0], b[i])


def test_com_phases_sharing_one_system_are_each_solve_com_phase_to_the_bit():
    segs = zmp_segments(np.array([0.1, -0.05]), np.array([0.3, 0.05]), 0.8, 0.2)
    values = [(np.zeros(2), np.ones(2)), (np.array([0.05, 0.0]), np.array([0.2, -0.01]))]
    for phase, (x0, xf) in zip(solve_com_phases(1.0, segs, values, OMEGA), values, strict=True):
        alone = solve_com_phase(1.0, segs, x0, xf, OMEGA)
        np.testing.assert_array_equal(phase.coeff_a, alone.coeff_a)
        np.testing.assert_array_equal(phase.coeff_b, alone.coeff_b)


def test_a_controller_shows_its_plan_whole_to_a_reader_from_outside():
    from walker.control.controller import WalkingController
    from walker.scenario import load_scenario

    ctrl = WalkingController(load_scenario("ten_steps"))
    assert ctrl._plan._filler is not None  # its own plan is lazy, nothing read yet
    for name in FLOAT_ROWS:
        assert not np.isnan(getattr(ctrl.plan, name)).any(), name


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    st.sampled_from([0.0, 0.1, 0.2, 0.4]),
    st.lists(st.floats(-0.3, 1.3), min_size=1, max_size=8),
    st.tuples(*[st.floats(-0.5, 0.5)] * 4),
)
def test_velocity_responses_are_the_phases_velocities_to_the_bit(dsd, taus, supports):
    """The re-plan's boundary responses (``velocity_responses``: the solves batched, the
    velocities formed together) against each ``ComPhase``'s own."""
    from walker.planning.com import velocity_responses

    support, nxt = np.array(supports[:2]), np.array(supports[2:])
    segs = zmp_segments(support, nxt, 1.0 - dsd, dsd)
    values = [(np.zeros(2), np.zeros(2)), (np.ones(2), np.zeros(2)), (np.zeros(2), np.ones(2))]
    times = 2.0 + np.array(taus)
    phases = solve_com_phases(2.0, segs, values, OMEGA)
    ours = velocity_responses(2.0, segs, values, OMEGA, times)
    for vel, phase in zip(ours, phases, strict=True):
        assert vel.tobytes() == phase.evaluate(times)[2].tobytes()


def test_a_lazy_plan_s_pieces_cover_each_phase_once_the_rest_after_the_first_two():
    from walker.planning.reference import _phase_pieces

    pieces = _phase_pieces(10, 210, 3, 16)
    assert [(b - a) for a, b, _ in pieces] == [16, 16, 168]
    assert pieces[0][0] == 10 and pieces[-1][1] == 210 and {k for *_, k in pieces} == {3}
    assert all(a[1] == b[0] for a, b in zip(pieces[:-1], pieces[1:], strict=True))
    assert _phase_pieces(0, 5, 1, 16) == [(0, 5, 1)]
    assert _phase_pieces(0, 20, 1, 16) == [(0, 16, 1), (16, 20, 1)]
    assert _phase_pieces(0, 800, 0, 800) == [(0, 800, 0)]  # an eager plan: one piece


def test_a_planner_s_deep_copy_shares_its_memos_and_plans_the_same_bits():
    """A forked walk's planner remembers what the original did (the memos are of pure functions,
    their results read-only), and both plan the same rows."""
    import copy

    fs = plan_footsteps(4, 0.2, 0.0, 0.15, turn=0.3)
    planner = ReferencePlanner(OMEGA, 1.0, 0.2, 0.05, DT, 1.0)
    planner.plan(fs.copy())
    twin = copy.deepcopy(planner)
    assert twin is not planner and twin._swing_memo is planner._swing_memo
    assert twin._com_boundaries._memo is planner._com_boundaries._memo
    mine, theirs = planner.plan(fs.copy(), 1, 3), twin.plan(fs.copy(), 1, 3)
    for name in ALL_ROWS:
        np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), err_msg=name)


@settings(max_examples=20, deadline=None, derandomize=True)
@given(_windows())
def test_a_plan_s_float_rows_are_views_of_its_block_at_their_offsets_and_stay_so_in_a_copy(window):
    """``Plan.block``: every float row array is the block's floats at its ``BLOCK_OFFSETS``
    (what the compiled tick reads a row from), in an eager and a lazy plan and in a deep copy of
    either (a forked walk's), whose rows are sampled into its own block."""
    import copy

    from walker.planning.reference import BLOCK_OFFSETS

    eager, lazy, rows = _eager_lazy_and_rows(window)
    for plan in (eager, lazy, copy.deepcopy(lazy)):
        n, block = plan.time.size, plan.block()
        assert block is not None
        for name, offset in BLOCK_OFFSETS.items():
            a = getattr(plan, name)
            assert a.base is block
            flat = block[n * offset : n * offset + a.size]
            assert np.shares_memory(flat, a) and flat.tobytes() == a.tobytes()
    twin = copy.deepcopy(lazy)
    for row in rows:
        twin.ensure(row)
    assert not np.shares_memory(twin.block(), lazy.block())
    for name in FLOAT_ROWS:
        np.testing.assert_array_equal(getattr(twin, name), getattr(eager, name), err_msg=name)
    assert twin.sampled_span() == (0, twin.time.size)


def test_a_plan_whose_rows_are_not_one_block_has_none():
    import dataclasses

    plan = ReferencePlanner(OMEGA, 1.0, 0.2, 0.05, DT, 1.0).plan(plan_footsteps(2, 0.2, 0.0, 0.1))
    assert plan.block() is not None
    assert dataclasses.replace(plan, zmp=plan.zmp.copy()).block() is None

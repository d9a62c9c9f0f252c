"""The full body's per-tick log call: ``record_packed`` against ``record_tick`` and
``fill_measured``, the functions it inlines, and the packed true state it reads; ``record_at``,
the call a tick makes, against ``record_packed`` and the scalar stores, on its address table."""

from __future__ import annotations

import numpy as np

from walker.control import tick_kernels as tk
from walker.interfaces import TRUE_STATE_SIZE, TrueState, true_state_of
from walker.walk_log import COMMAND_PLANAR, PLANAR_SLOT, fill_measured, record_tick

TICKS = 30
OMEGA = 3.13  # [1/s], a LIPM frequency
NQ = 9


def _buffers():
    planar = np.full((TICKS, len(PLANAR_SLOT), 2), np.nan)
    return planar, np.full((TICKS, 9), np.nan), np.full((TICKS, NQ), np.nan)


def _tick(rng: np.random.Generator):
    command = rng.normal(size=tk.OUT_SIZE)
    truth = rng.normal(size=TRUE_STATE_SIZE)
    return command, rng.normal(size=2), truth, rng.normal(size=NQ)


def test_a_packed_true_state_is_views_of_its_block_in_field_order():
    block = np.arange(float(TRUE_STATE_SIZE))
    state = true_state_of(block)
    sizes = {"left_foot": 3, "right_foot": 3}
    at = 0
    for name in ("com", "com_velocity", "zmp", "left_foot", "right_foot", "zmp_offset"):
        n = sizes.get(name, 2)
        value = getattr(state, name)
        assert value.base is block and value.tolist() == block[at : at + n].tolist(), name
        at += n
    assert (state.left_foot_yaw, state.right_foot_yaw, state.heading) == (14.0, 15.0, 16.0)
    assert at + 3 == TRUE_STATE_SIZE == len(TrueState.__dataclass_fields__) * 2 - 1


def test_record_packed_is_record_tick_then_the_next_tick_s_fill_measured_bit_for_bit():
    from walker.runner_kernels import record_packed

    rng = np.random.default_rng(7)
    noise = rng.normal(0.0, 1e-3, size=(TICKS, 2, 2))
    for tick in (0, 11, TICKS - 1):  # the last: no next tick to fill
        command, dcm_preview, truth, qpos = _tick(rng)
        expected = _buffers()
        planar, poses, qpos_log = expected
        state = true_state_of(truth)
        planar_signals = [command[i : i + 2] for i in range(0, 16, 2)]
        record_tick(
            planar, poses, qpos_log, tick, *planar_signals, dcm_preview, state.zmp,
            state.left_foot, state.right_foot, state.left_foot_yaw, state.right_foot_yaw,
            state.heading, qpos,
        )  # fmt: skip
        if tick + 1 < TICKS:
            fill_measured(
                planar, tick + 1, state.com, state.com_velocity, state.zmp_offset, OMEGA, noise
            )
        for fn in (record_packed, record_packed.py_func):
            got = _buffers()
            fn(*got, tick, command, dcm_preview, truth, qpos, OMEGA, noise)
            for a, b in zip(expected, got, strict=True):
                assert a.tobytes() == b.tobytes()
        assert len(planar_signals) == len(COMMAND_PLANAR) - 1  # and dcm_preview


def test_the_command_block_s_first_planar_signals_are_the_command_s_in_log_order():
    offsets = (
        tk.ZMP_REFERENCE, tk.DEMAND, tk.DESIRED, tk.COM_REFERENCE, tk.DCM_REFERENCE,
        tk.COM_ESTIMATE, tk.DCM_ESTIMATE, tk.COM_DESIRED,
    )  # fmt: skip
    assert offsets == tuple(range(0, 16, 2))
    assert COMMAND_PLANAR[:8] == (
        "zmp_reference", "zmp_demand", "zmp_desired", "com_reference", "dcm_reference",
        "com_estimate", "dcm_estimate", "com_command",
    )  # fmt: skip


def _tick_buffers():
    """The five per-tick buffers ``record_at`` writes besides ``record_packed``'s."""
    return (
        np.zeros(TICKS, dtype=np.int64), np.full(TICKS, np.nan), np.zeros(TICKS, dtype=np.int64),
        np.zeros(TICKS, dtype=np.int64), np.zeros(TICKS, dtype=bool),
    )  # fmt: skip


def test_record_at_is_record_packed_and_the_command_s_scalars_on_the_table_s_arrays():
    from walker.runner_kernels import log_table, record_at, record_packed

    rng = np.random.default_rng(8)
    noise = rng.normal(0.0, 1e-3, size=(TICKS, 2, 2))
    for tick in (0, 12, TICKS - 1):
        command, dcm_preview, truth, qpos = _tick(rng)
        block = np.concatenate([truth, rng.normal(size=5)])  # the robot's block goes on
        scalars = (int(rng.integers(0, 9)), float(rng.normal()), -1, 3, bool(tick % 2))
        expected = _buffers()
        record_packed.py_func(*expected, tick, command, dcm_preview, block, qpos, OMEGA, noise)
        for fn in (record_at, record_at.py_func):
            got, ticks = _buffers(), _tick_buffers()
            table = log_table(*got, noise, *ticks, block, qpos)
            fn(table, tick, command, dcm_preview, *scalars, OMEGA)
            for a, b in zip(expected, got, strict=True):
                assert a.tobytes() == b.tobytes()
            assert [t[tick].item() for t in ticks] == list(scalars)
            untouched = np.arange(TICKS) != tick
            assert not ticks[0][untouched].any() and np.isnan(ticks[1][untouched]).all()


def test_a_log_table_refuses_an_array_not_laid_out_as_record_at_reads_it():
    import pytest

    from walker.runner_kernels import log_table

    planar, poses, qpos_log = _buffers()
    noise, ticks = np.zeros((TICKS, 2, 2)), _tick_buffers()
    truth, qpos = np.zeros(TRUE_STATE_SIZE), np.zeros(NQ)
    log_table(planar, poses, qpos_log, noise, *ticks, truth, qpos)  # as laid out: fine
    with pytest.raises(ValueError, match="argument 1"):
        log_table(planar, poses.T.copy().T, qpos_log, noise, *ticks, truth, qpos)
    with pytest.raises(ValueError, match="argument 8"):
        log_table(planar, poses, qpos_log, noise, *ticks[:4], ticks[4].astype(int), truth, qpos)
    with pytest.raises(ValueError, match="fewer than"):
        log_table(planar, poses, qpos_log, noise, *ticks, truth[:-1], qpos)

"""The walk's log: the measured rows a tick writes, and the named arrays a finished run splits."""

from __future__ import annotations

import numpy as np

from walker.walk_log import (
    COMMAND_PLANAR,
    LOG_PLANAR,
    MEASURED_PLANAR,
    PLANAR_SLOT,
    POSE_COLUMNS,
    WalkLog,
    fill_measured,
    record_tick,
)

TICKS = 40
OMEGA = 3.13  # [1/s], a LIPM frequency


def _inputs(rng: np.random.Generator, tick: int):
    com, com_velocity, zmp_offset = rng.normal(size=(3, 2)) * (0.3, 0.5)
    noise = rng.normal(0.0, 1e-3, size=(TICKS, 2, 2))
    return com, com_velocity, zmp_offset, noise


def test_the_buffer_slots_are_each_logged_signal_once():
    assert sorted(PLANAR_SLOT) == sorted(LOG_PLANAR)
    assert sorted(PLANAR_SLOT.values()) == list(range(len(LOG_PLANAR)))
    measured = [PLANAR_SLOT[k] for k in MEASURED_PLANAR]
    assert measured == list(range(len(COMMAND_PLANAR), len(COMMAND_PLANAR) + len(measured)))


def test_fill_measured_writes_the_true_and_noisy_com_and_dcm_of_its_tick_only():
    rng = np.random.default_rng(3)
    for tick in (0, 17, TICKS - 1):
        com, com_velocity, zmp_offset, noise = _inputs(rng, tick)
        planar = np.full((TICKS, len(PLANAR_SLOT), 2), np.nan)
        fill_measured(planar, tick, com, com_velocity, zmp_offset, OMEGA, noise)
        dcm = com + com_velocity / OMEGA  # the DCM as the controller defines it (NumPy's floats)
        expected = {
            "com_true": com,
            "dcm_true": dcm,
            "com_measured": com + noise[tick, 0],
            "dcm_measured": dcm + noise[tick, 1],
            "zmp_offset": zmp_offset,
        }
        for key, value in expected.items():
            assert np.array_equal(planar[tick, PLANAR_SLOT[key]], value), key
        others = np.delete(planar, tick, axis=0)
        unwritten = [PLANAR_SLOT[k] for k in LOG_PLANAR if k not in MEASURED_PLANAR]
        assert np.isnan(others).all() and np.isnan(planar[tick, unwritten]).all()


def test_a_finished_log_names_each_slot_in_the_log_key_order():
    log = WalkLog(TICKS, 0.005, None)
    for slot in PLANAR_SLOT.values():
        log.planar[:, slot] = slot + np.arange(2)

    class _Footsteps:
        landings = np.zeros((0, 2))
        landing_yaws = np.zeros(0)

    class _Controller:
        nominal_footsteps = footsteps = _Footsteps()
        adjustments: list = []

    class _Pushes:
        windows = ()

    out = log.finished(TICKS - 5, _Controller(), [], _Pushes(), False, False)
    assert [k for k in out if k in PLANAR_SLOT] == list(LOG_PLANAR)
    for key, slot in PLANAR_SLOT.items():
        assert out[key].shape == (TICKS - 5, 2) and out[key].flags.c_contiguous
        assert np.array_equal(out[key], np.tile(slot + np.arange(2.0), (TICKS - 5, 1))), key


def test_record_tick_writes_its_tick_s_command_zmp_feet_headings_and_qpos():
    rng = np.random.default_rng(5)
    nq = 9
    for tick in (0, 17, TICKS - 1):
        command = rng.normal(size=(len(COMMAND_PLANAR), 2))
        zmp, left, right = rng.normal(size=2), rng.normal(size=3), rng.normal(size=3)
        qpos, yaws = rng.normal(size=nq), rng.uniform(-np.pi, np.pi, size=3).tolist()
        planar = np.full((TICKS, len(PLANAR_SLOT), 2), np.nan)
        poses, qpos_log = np.full((TICKS, 9), np.nan), np.full((TICKS, nq), np.nan)
        record_tick(planar, poses, qpos_log, tick, *command, zmp, left, right, *yaws, qpos)
        for key, value in zip(COMMAND_PLANAR, command, strict=True):
            assert planar[tick, PLANAR_SLOT[key]].tolist() == value.tolist(), key
        assert planar[tick, PLANAR_SLOT["zmp_measured"]].tolist() == zmp.tolist()
        unwritten = [PLANAR_SLOT[key] for key in MEASURED_PLANAR]
        assert np.isnan(planar[tick, unwritten]).all()
        for key, value in (("left_foot", left), ("right_foot", right)):
            assert poses[tick, POSE_COLUMNS[key]].tolist() == value.tolist()
        keys = ("left_foot_yaw", "right_foot_yaw", "heading")
        assert [poses[tick, POSE_COLUMNS[key]] for key in keys] == yaws
        assert qpos_log[tick].tolist() == qpos.tolist()
        others = np.delete(np.arange(TICKS), tick)
        assert np.isnan(planar[others]).all() and np.isnan(poses[others]).all()
        assert np.isnan(qpos_log[others]).all()
        # no configuration logged: an empty one
        empty = np.empty((TICKS, 0))
        record_tick(planar, poses, empty, tick, *command, zmp, left, right, *yaws, empty[0])


def test_a_finished_log_splits_the_poses_into_the_feet_and_headings_in_key_order():
    log = WalkLog(TICKS, 0.005, None)
    log.poses[:] = np.arange(TICKS * 9.0).reshape(TICKS, 9)

    class _Footsteps:
        landings = np.zeros((0, 2))
        landing_yaws = np.zeros(0)

    class _Controller:
        nominal_footsteps = footsteps = _Footsteps()
        adjustments: list = []

    class _Pushes:
        windows = ()

    ticks = TICKS - 5
    out = log.finished(ticks, _Controller(), [], _Pushes(), False, False)
    keys = list(out)
    assert keys.index("walking_state") + 1 == keys.index("left_foot")
    assert keys[keys.index("left_foot") : keys.index("heading") + 1] == list(POSE_COLUMNS)
    for key, columns in POSE_COLUMNS.items():
        expected = log.poses[:ticks, columns]
        if key in ("left_foot_yaw", "right_foot_yaw", "heading"):
            expected = np.unwrap(expected)
        assert out[key].flags.c_contiguous and out[key].dtype == np.float64
        assert np.array_equal(out[key], expected), key

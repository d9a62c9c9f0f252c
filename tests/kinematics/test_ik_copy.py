"""A deep copy of the IK (a walk forked at a push) tracks and solves exactly as the original."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from walker.kinematics import IKTargets, WholeBodyIK

TICKS = 20  # tracks before and after the copy


def _targets(ik: WholeBodyIK, tick: int) -> IKTargets:
    """A COM and a swing sole moving a little each tick, the torso yawing."""
    home = ik.forward_kinematics(ik.home_configuration())
    s = 0.002 * tick
    return dataclasses.replace(
        home,
        com_world=home.com_world + [s, 0.5 * s, -0.2 * s],
        right_foot_position=home.right_foot_position + [2 * s, 0.0, s],
        torso_rotation=Rotation.from_euler("z", s).as_matrix(),
    )


def _results(ik: WholeBodyIK, ticks: range) -> list[np.ndarray]:
    out = []
    for tick in ticks:
        r = ik.track(_targets(ik, tick))
        out.append(np.concatenate([r.q, [r.com_error_m, r.foot_error_m, r.foot_error_rad]]))
    out.append(ik.solve_detailed(_targets(ik, ticks.stop)).q)  # the full solve's buffers too
    return out


def test_a_deep_copy_tracks_bit_for_bit_as_the_original_would_and_leaves_it_alone():
    ik = WholeBodyIK()
    for tick in range(TICKS):
        ik.track(_targets(ik, tick))
    twin = copy.deepcopy(ik)
    reference = copy.deepcopy(ik)
    after = range(TICKS, 2 * TICKS)
    copied = _results(twin, after)
    # the copy's views are on its own storage, not the original's
    assert not np.shares_memory(twin._track_views[6], ik._track_views[6])
    assert not np.shares_memory(twin._track_normal, ik._track_normal)
    original = _results(ik, after)  # the original, untouched by the copy's ticks
    for a, b in zip(copied, original, strict=True):
        np.testing.assert_array_equal(a, b)
    # and a fresh IK brought to the same tick from the start agrees too (nothing is stale)
    fresh = WholeBodyIK()
    for tick in range(TICKS):
        fresh.track(_targets(fresh, tick))
    for a, b in zip(_results(fresh, after), _results(reference, after), strict=True):
        np.testing.assert_array_equal(a, b)

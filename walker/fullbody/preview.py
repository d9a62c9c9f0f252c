"""The ZMP offset the planned walk's own motion will make: the whole body's angular momentum along
the plan, computed before the walk (``controller.momentum_preview``).

The LIPM's COM obeys the CMP, the ZMP less the offset the centroidal angular momentum makes,
``(-Ldot_y, Ldot_x) / (m g)``. On the full body most of it is the swing leg: on fast steps it is
0.1-0.5 m of ZMP at lift-off and touch-down, where the sole is 0.1 m from its centre to its toe.
Fed back as it happens (``controller.momentum_feedforward``), the ZMP it asks for is often beyond
the sole: on SD 0.63 s, SL 0.28 m, 0.24 s of double support, the ZMP demand is outside the
support polygon in about a fifth of the walking ticks and the sagittal DCM runs centimetres ahead
of its plan after every lift-off. Known ahead, it can be planned for instead: ``predicted_zmp_offsets`` runs the stabilizer's own kinematics along the plan's targets
(the COM reference one tick ahead, as the controller commands it, the feet's planned paths, the
torso upright at the plan's base heading) and forms the offset of that motion exactly as the
stabilizer forms the one it feeds back (``MomentumOffset``: the momentum's rate over one tick,
the median of three ticks).
"""

from __future__ import annotations

import copy
import hashlib
import math
from collections import OrderedDict
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from walker.fullbody.stabilizer import MomentumOffset, Stabilizer, yaw_rotation
from walker.kinematics import IDENTITY_ROTATION
from walker.kinematics.whole_body import CommandKinematics
from walker.planning import Plan

__all__ = ["predicted_zmp_offsets"]

CACHED = 8  # predictions kept per process: a push map's cells share their scenario's
_CACHE: OrderedDict[bytes, NDArray[np.float64]] = OrderedDict()


def predicted_zmp_offsets(stabilizer: Stabilizer, plan: Plan) -> NDArray[np.float64]:
    """The ZMP offset [m] (ticks, 2) that the plan's motion makes, one row per plan row.

    Run on a copy of the stabilizer's kinematics at its reset stance, so the walk itself is not
    touched; ``plan`` must be complete (every row sampled) and start at tick 0. The result depends
    on nothing else, so it is kept per process, keyed by the exact bits of all of that (a push
    search's or map's walks differ in their pushes only, which the plan does not see).
    """
    key = _key(stabilizer, plan)
    cached = _CACHE.get(key)
    if cached is None:
        cached = _CACHE[key] = _predict(stabilizer, plan)
        while len(_CACHE) > CACHED:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return cached.copy()


def _key(stabilizer: Stabilizer, plan: Plan) -> bytes:
    digest = hashlib.blake2b(digest_size=32)
    ik = stabilizer.kinematics.ik
    start = stabilizer.kinematics.start_configuration
    for part in (
        plan.com, plan.left_foot, plan.right_foot, plan.left_yaw, plan.right_yaw, plan.base_yaw,
        np.asarray(start), np.array([stabilizer.dt, stabilizer.description.mass]),
    ):  # fmt: skip
        digest.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
    digest.update(f"{ik.model.name}|{ik.model.nq}|{stabilizer.heading_tracking}".encode())
    return digest.digest()


def _predict(stabilizer: Stabilizer, plan: Plan) -> NDArray[np.float64]:
    """The stabilizer's per-tick kinematics along the plan (``CommandKinematics.track`` then
    ``angular_momentum``, as ``Stabilizer._expect_offset`` runs them), without what the walk
    keeps of a tick and the preview never reads (the residual, ``IKResult``, the velocity
    cache): the same floats. The reach check of upright soles is made for every row at once,
    raising at the first row that fails, where ``track`` would have."""
    # its own copy, sharing only the robot's description (read-only, and most of a deep copy's
    # objects)
    robot = stabilizer.kinematics.ik.robot
    kinematics = copy.deepcopy(stabilizer.kinematics, {id(robot): robot})
    kinematics.reset()
    dt = stabilizer.dt
    offsets = MomentumOffset(stabilizer.description.mass, dt)
    turns = stabilizer.heading_tracking
    n = plan.zmp.shape[0]
    ik = kinematics.ik
    update = offsets.update_floats
    left_feet, right_feet = plan.left_foot[:n], plan.right_foot[:n]
    # the controller commands the COM one tick ahead (the last row: the plan's last)
    com_ahead = np.concatenate((plan.com[1:n], plan.com[n - 1 : n]))
    out: list[tuple[float, float]] = [(0.0, 0.0)] * n  # rows without an offset yet: zero
    # one warm-started iteration a tick, as the stabilizer does (the momentum is that of the
    # last two ticks' solutions)
    refused = -1  # the first row the reach check refuses (upright soles; else each row's own)
    if turns:
        momenta = _turning_momenta(kinematics, plan, com_ahead, left_feet, right_feet, dt)
    else:
        # the rows before it run, then the check raises there, as ``track`` would have
        refused = ik.reach.first_out_of_reach(left_feet, right_feet)
        stop = n if refused < 0 else refused
        rows = (com_ahead[:stop], left_feet[:stop], right_feet[:stop])
        momenta = kinematics.plan_momenta(*rows, dt)
    for k, momentum in enumerate(momenta):
        if momentum is not None:
            offset = update(momentum)
            if offset is not None:
                out[k] = offset
    if refused >= 0:
        identity = IDENTITY_ROTATION
        ik.reach.check(left_feet[refused], identity, right_feet[refused], identity)  # raises
    return np.array(out, dtype=np.float64).reshape(n, 2)


def _turning_momenta(
    kinematics: CommandKinematics,
    plan: Plan,
    com_ahead: NDArray[np.float64],
    left_feet: NDArray[np.float64],
    right_feet: NDArray[np.float64],
    dt: float,
) -> Iterator[list[float] | None]:
    """``CommandKinematics.plan_momenta`` along a plan that turns: each row's soles and torso
    turned to the plan's headings (``_Headings``) and its reach checked, then
    ``plan_stepper``'s momentum (None at the first row)."""
    row_step, check = kinematics.plan_stepper(dt), kinematics.ik.reach.check
    headings = _Headings(plan)
    for k, (com, left_foot, right_foot) in enumerate(
        zip(com_ahead.tolist(), left_feet, right_feet, strict=True)
    ):
        left, right, torso = headings.rotations(k)
        check(left_foot, left, right_foot, right)
        yield row_step(com, left_foot, right_foot, torso, left, right)


class _Headings:
    """The soles' and the torso's rotations along a plan that turns (``yaw_rotation`` of its
    headings), each made again only when its heading changes: the plan holds a heading for
    most rows, and the IK reads its rotation targets without writing them."""

    def __init__(self, plan: Plan) -> None:
        self._yaws = (plan.left_yaw.tolist(), plan.right_yaw.tolist(), plan.base_yaw.tolist())
        self._last = [(math.nan, IDENTITY_ROTATION)] * 3  # (heading, its rotation) per channel

    def rotations(self, row: int) -> list[NDArray[np.float64]]:
        """The left sole's, the right sole's and the torso's rotation at ``row``."""
        out = []
        for channel, yaws in enumerate(self._yaws):
            yaw = yaws[row]
            last_yaw, rotation = self._last[channel]
            if yaw != last_yaw:
                rotation = yaw_rotation(yaw)
                self._last[channel] = (yaw, rotation)
            out.append(rotation)
        return out

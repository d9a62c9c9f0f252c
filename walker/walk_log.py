"""The log of a walk: per-tick buffers the closed loop fills, and the arrays of a finished run.

``walker.runner.Walk`` writes one row per control tick into buffers allocated for the longest
walk up front; ``WalkLog.finished`` cuts them to the ticks simulated and adds what is known only
at the end (the footsteps as planned, adjusted and landed, the pushes, the adjustments).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from walker.control import WalkingController
    from walker.interfaces import PushSchedule

__all__ = [
    "COMMAND_PLANAR",
    "LOG_PLANAR",
    "MEASURED_PLANAR",
    "PLANAR_SLOT",
    "POSE_COLUMNS",
    "TICK_ARRAYS",
    "Landing",
    "WalkLog",
    "fill_measured",
    "record_tick",
]

# The planar signals, (tick, plane) each, in the order of the log's keys
LOG_PLANAR = (
    "zmp_reference", "zmp_demand", "zmp_desired", "zmp_measured",
    "com_reference", "dcm_reference", "com_true", "dcm_true",
    "com_measured", "dcm_measured", "com_estimate", "dcm_estimate", "com_command", "zmp_offset",
    "dcm_preview",
)  # fmt: skip
# The shared buffer's key axis: what the controller's command gives, what the runner derives
# from the true state (``fill_measured``, before the controller's update), then the ZMP
# measured over the tick's physics (the command's and that one after the step,
# ``record_tick``). Each ``LOG_PLANAR`` key once.
COMMAND_PLANAR = (
    "zmp_reference", "zmp_demand", "zmp_desired", "com_reference", "dcm_reference",
    "com_estimate", "dcm_estimate", "com_command", "dcm_preview",
)  # fmt: skip
MEASURED_PLANAR = ("com_true", "dcm_true", "com_measured", "dcm_measured", "zmp_offset")
PLANAR_SLOT = {key: i for i, key in enumerate((*COMMAND_PLANAR, *MEASURED_PLANAR, "zmp_measured"))}
_MEASURED_FIRST = len(COMMAND_PLANAR)  # PLANAR_SLOT["com_true"]: a constant to numba


def fill_measured(
    planar: NDArray[np.float64],
    tick: int,
    com: NDArray[np.float64],
    com_velocity: NDArray[np.float64],
    zmp_offset: NDArray[np.float64],
    omega: float,
    noise: NDArray[np.float64],
) -> None:
    """Tick ``tick``'s ``MEASURED_PLANAR`` rows of ``planar`` (ticks, ``PLANAR_SLOT``, plane)
    from the true COM [m], its velocity [m/s] and the ZMP offset [m] (2,) each: the true DCM
    ``com + com_velocity / omega`` (``omega`` [1/s], the DCM as the controller defines it) and
    the measured COM and DCM, the true ones plus ``noise[tick]`` ((ticks, 2, 2): COM, DCM).

    Plain floats, the IEEE operations NumPy's array arithmetic does: the lipm walk's and a
    full-body run of ticks' first; ``walker.runner_kernels.record_packed`` does the same
    arithmetic for the full body's later ticks.
    """
    # Python floats (the same IEEE operations as on NumPy's scalars, at a third of the cost),
    # written entry by entry: a tuple of rows costs NumPy more to parse than eight stores
    row = planar[tick]
    first = _MEASURED_FIRST
    c0, c1 = com.tolist()
    v0, v1 = com_velocity.tolist()
    (nc0, nc1), (nd0, nd1) = noise[tick].tolist()
    d0 = c0 + v0 / omega
    d1 = c1 + v1 / omega
    row[first, 0] = c0
    row[first, 1] = c1
    row[first + 1, 0] = d0
    row[first + 1, 1] = d1
    row[first + 2, 0] = c0 + nc0
    row[first + 2, 1] = c1 + nc1
    row[first + 3, 0] = d0 + nd0
    row[first + 3, 1] = d1 + nd1
    row[first + 4] = zmp_offset


# The measured feet and heading share one (tick, 9) buffer: these keys' columns in it
POSE_COLUMNS = {
    "left_foot": slice(0, 3), "right_foot": slice(3, 6), "left_foot_yaw": 6,
    "right_foot_yaw": 7, "heading": 8,
}  # fmt: skip
_ZMP_MEASURED = PLANAR_SLOT["zmp_measured"]
_COMMANDS = len(COMMAND_PLANAR)


def record_tick(
    planar: NDArray[np.float64],
    poses: NDArray[np.float64],
    qpos_log: NDArray[np.float64],
    tick: int,
    zmp_reference: NDArray[np.float64],
    zmp_demand: NDArray[np.float64],
    zmp_desired: NDArray[np.float64],
    com_reference: NDArray[np.float64],
    dcm_reference: NDArray[np.float64],
    com_estimate: NDArray[np.float64],
    dcm_estimate: NDArray[np.float64],
    com_command: NDArray[np.float64],
    dcm_preview: NDArray[np.float64],
    zmp: NDArray[np.float64],
    left_foot: NDArray[np.float64],
    right_foot: NDArray[np.float64],
    left_foot_yaw: float,
    right_foot_yaw: float,
    heading: float,
    qpos: NDArray[np.float64],
) -> None:
    """Tick ``tick``'s command and its state after the physics into the log's buffers: the
    command's planar signals [m] (2,) each into ``planar``'s ``COMMAND_PLANAR`` rows (the
    first slots, in that order), the ZMP measured over the tick [m] (2,) into its
    ``zmp_measured``, the soles [m] (3,) each, their headings and the base's [rad] into
    ``poses`` (``POSE_COLUMNS``), and the configuration ``qpos`` into ``qpos_log`` (empty ones:
    nothing). Copies only, in NumPy calls: the lipm walk's; the full body's loop makes the same
    copies in its compiled ``walker.runner_kernels.record_packed``."""
    row = planar[tick]
    # one assignment of the nine (2,) arrays (NumPy stacks them into the rows it writes)
    row[:_COMMANDS] = (
        zmp_reference, zmp_demand, zmp_desired, com_reference, dcm_reference, com_estimate,
        dcm_estimate, com_command, dcm_preview,
    )  # fmt: skip
    row[_ZMP_MEASURED] = zmp
    pose = poses[tick]
    pose[0:3] = left_foot
    pose[3:6] = right_foot
    pose[6], pose[7], pose[8] = left_foot_yaw, right_foot_yaw, heading
    if qpos.size:
        qpos_log[tick] = qpos


# The per-tick arrays ``WalkLog.tick_buffers`` hands out, in its order
TICK_ARRAYS = (
    "phase", "heading_reference", "swing_side", "walking_state", "demand_outside_support",
    "push_force",
)  # fmt: skip

# (step, time [s], planned landing (2,), landed sole (2,), planned yaw, landed yaw [rad])
Landing = tuple[int, float, NDArray[np.float64], NDArray[np.float64], float, float]


class WalkLog:
    """The buffers of a walk of at most ``n`` ticks of ``dt`` [s].

    Attributes:
        planar: the planar signals, one (tick, ``PLANAR_SLOT`` key, plane) buffer filled with
            three writes per tick and split into the named arrays at the end.
        poses: the soles' positions, their headings and the base's, (tick, 9), split by
            ``POSE_COLUMNS`` at the end.
        arrays: every other logged array by name (and the planar and pose keys, None until
            the end); ``qpos`` when the backend has a configuration of ``qpos_size`` entries
            (for video).
    """

    def __init__(self, n: int, dt: float, qpos_size: int | None) -> None:
        self.planar = np.full((n, len(PLANAR_SLOT), 2), np.nan)
        log: dict[str, NDArray] = dict.fromkeys(LOG_PLANAR)  # type: ignore[arg-type]
        log["time"] = np.arange(n) * dt
        log["phase"] = np.zeros(n, dtype=np.int64)
        log["swing_side"] = np.zeros(n, dtype=np.int64)
        log["walking_state"] = np.zeros(n, dtype=np.int64)  # walker.walking_state codes
        # the soles [m]; headings [rad]: each sole's and the base's (measured; the plan's on
        # lipm), in ``poses``; the plan's heading
        self.poses = np.full((n, 9), np.nan)
        log.update(dict.fromkeys(POSE_COLUMNS))  # type: ignore[arg-type]
        log["heading_reference"] = np.full(n, np.nan)
        log["demand_outside_support"] = np.zeros(n, dtype=bool)
        log["push_force"] = np.zeros((n, 3))
        if qpos_size is not None:  # full body: the configuration at every tick
            log["qpos"] = np.full((n, qpos_size), np.nan)
        self.arrays = log

    def tick_buffers(self) -> tuple[NDArray, ...]:
        """What a tick writes besides ``planar`` and ``poses``, for a run of ticks (never kept:
        a deep copy of the log holds no second reference): the arrays ``TICK_ARRAYS`` names,
        then ``qpos`` ((ticks, 0) without one)."""
        log = self.arrays
        qpos = log.get("qpos")
        if qpos is None:
            qpos = np.empty((self.planar.shape[0], 0))
        return (*(log[k] for k in TICK_ARRAYS), qpos)

    def snapshot(self, row: int, ctrl: WalkingController, steps_taken: int) -> dict[str, NDArray]:
        """Tick ``row``'s planar signals ((2,) each), feet, push force, phase and heading
        reference, with the footsteps as planned and as ``ctrl`` has adjusted them so far and
        the ``steps_taken``: ``walker.runner.Walk.snapshot``."""
        log = self.arrays
        out = {key: self.planar[row, PLANAR_SLOT[key]].copy() for key in LOG_PLANAR}
        for key in ("left_foot", "right_foot"):
            out[key] = np.array(self.poses[row, POSE_COLUMNS[key]])
        for key in ("push_force", "phase", "swing_side", "walking_state"):
            out[key] = np.array(log[key][row])
        out["footsteps_planned"] = ctrl.nominal_footsteps.landings.copy()
        out["footsteps_final"] = ctrl.footsteps.landings.copy()
        out["footsteps_planned_yaw"] = ctrl.nominal_footsteps.landing_yaws.copy()
        out["footsteps_final_yaw"] = ctrl.footsteps.landing_yaws.copy()
        out["steps_taken"] = np.array(steps_taken)
        out["heading_reference"] = np.array(log["heading_reference"][row])
        return out

    def finished(
        self,
        ticks: int,
        ctrl: WalkingController,
        landings: list[Landing],
        pushes: PushSchedule,
        touchdowns: bool,
        retimings: bool,
    ) -> dict[str, NDArray]:
        """The run's log: the first ``ticks`` rows of every buffer, the headings unwrapped, and
        the footsteps, landings, pushes and adjustments (with ``touchdowns`` and ``retimings``
        when the scenario detects touch-downs or adapts the step timing)."""
        log = dict(self.arrays)
        done = slice(0, ticks)
        planar, poses = self.planar, self.poses
        for key in list(log):
            if key in LOG_PLANAR:
                log[key] = np.ascontiguousarray(planar[done, PLANAR_SLOT[key]])
            elif key in POSE_COLUMNS:
                log[key] = np.ascontiguousarray(poses[done, POSE_COLUMNS[key]])
            else:
                log[key] = log[key][done]
        for key in ("left_foot_yaw", "right_foot_yaw", "heading"):  # continuous across +-pi
            log[key] = np.unwrap(log[key]) if log[key].size else log[key]
        log["footsteps_planned"] = ctrl.nominal_footsteps.landings.copy()
        log["footsteps_final"] = ctrl.footsteps.landings.copy()
        log["footsteps_landed"] = np.array([lnd[3] for lnd in landings]).reshape(-1, 2)
        log["footsteps_planned_yaw"] = ctrl.nominal_footsteps.landing_yaws.copy()
        log["footsteps_final_yaw"] = ctrl.footsteps.landing_yaws.copy()
        log["footsteps_landed_yaw"] = np.array([lnd[5] for lnd in landings])
        log["landing_times"] = np.array([lnd[1] for lnd in landings])
        log["pushes"] = np.array([[w.time, w.duration, *w.force] for w in pushes.windows]).reshape(
            -1, 5
        )
        log["adjustments"] = np.array([[t, k, *off] for t, k, off in ctrl.adjustments]).reshape(
            -1, 4
        )
        if touchdowns:  # (time, step, how early [s]) of each
            log["touchdowns"] = np.array(ctrl.touchdowns).reshape(-1, 3)
        if retimings:  # (time, step, touch-down time) of each re-timing [s]
            log["retimings"] = np.array(ctrl.retimings).reshape(-1, 3)
        return log

"""Push-recovery thresholds: the largest push a scenario survives, and the LIPM bound it sits under.

The search runs on a lattice of forces ``k * resolution`` (k a whole number): it doubles k from a
start value until the robot falls, then bisects the last survive/fall bracket until the two ends are
one lattice step apart. Every simulation is a fresh ``walker.run`` of the scenario with one extra
horizontal push appended to its pushes; nothing but the scenario is shared between runs. The
answer therefore satisfies, by construction, "a run at ``max_force_n`` survives and a run at
``max_force_n + resolution`` falls" (both runs are part of the search and are reported).

With ``jobs > 1`` the workers are kept busy with the forces the sequential search could ask for
next (breadth-first over its possible outcomes, "survive" first); whenever a result arrives the
sequential search is replayed over everything known. Its answer is therefore identical to
``jobs = 1`` whatever the outcomes (even if they are not monotonic in the force), only it waits
for fewer results (``rounds``) at the price of some wasted simulations (``sims``).

The bound. In the LIPM the DCM error e obeys de/dt = omega (e - dp), with dp the ZMP offset from
its reference, confined to the support polygon. A short push of F newtons for ``duration`` seconds
changes the COM velocity by F duration / m and the DCM by that over omega. With fixed footsteps
the largest DCM jump that can still be caught is the distance from the reference ZMP to the edge
of the support polygon along the push direction (half the foot length forwards, half the foot
width sideways in single support), so ``bound_force_n = m omega jump / duration``. One adjusted
step of reach r (``step_adjustment.max_offset``, a box in x and y) landing at the planned time,
``time_left`` after the push, adds ``r exp(-omega time_left)`` to the catchable jump (obliquely:
the polygon grown by the reach box scaled by that factor). omega here is
the real robot's, from ``robot.com_height`` (the physics), not the controller's assumed height.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time as _time
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from walker.control import SupportPolygon, foot_corners
from walker.control.lipm import omega_for_height
from walker.errors import BackendUnavailableError, ScenarioError, WalkerError
from walker.planning.footsteps import rotation_2d
from walker.scenario import Push, Scenario

__all__ = [
    "DIRECTIONS",
    "MAX_FORCE_N",
    "PushBound",
    "ThresholdResult",
    "parse_direction",
    "push_bound",
    "find_threshold",
    "add_arguments",
    "run_command",
    "write_json_atomic",
]

DIRECTIONS = {"forward": 0.0, "left": 90.0, "backward": 180.0, "right": 270.0}
MAX_FORCE_N = 1e5  # the largest push force component a scenario accepts [N]
DEFAULT_START_FORCE_N = 100.0  # first force of the doubling phase [N]

Progress = Callable[[str], None]


# -- input -------------------------------------------------------------------------------------
def parse_direction(text: str | float, option: str = "--direction") -> float:
    """A direction word (forward, backward, left, right) or an angle in degrees -> [0, 360) deg.

    Angles are counter-clockwise from world +x, the direction the walk starts in: forward 0,
    left 90. They stay in the world frame on a turning gait (not the robot's heading).
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value = float(text)
    else:
        word = str(text).strip().lower()
        if word in DIRECTIONS:
            return DIRECTIONS[word]
        try:
            value = float(word)
        except ValueError:
            raise ScenarioError(
                option,
                "direction",
                f"must be one of {', '.join(DIRECTIONS)} or an angle in degrees, got {text!r}",
            ) from None
    if not math.isfinite(value):
        raise ScenarioError(option, "direction", f"must be a finite angle in degrees, got {text!r}")
    return value % 360.0


def _check_push(scenario: Scenario, time: float, duration: float) -> tuple[float, float]:
    """Validate the push window; returns it rounded to whole physics steps (as PushSchedule does)."""
    dt = scenario.simulation.dt
    if not (math.isfinite(duration) and duration > 0):
        raise ScenarioError(
            "--duration", "duration", f"must be a positive number [s], got {duration!r}"
        )
    if duration < dt - 1e-12:
        raise ScenarioError(
            "--duration", "duration", f"must be at least simulation.dt ({dt:g} s), got {duration!r}"
        )
    if not (math.isfinite(time) and time >= 0):
        raise ScenarioError("--time", "time", f"must be a non-negative time [s], got {time!r}")
    first, n = int(round(time / dt)), max(1, int(round(duration / dt)))
    if (first + n) * dt > scenario.total_time + 1e-9:
        raise ScenarioError(
            "--time", "time", f"the push must end within the run (0 to {scenario.total_time:g} s)"
        )
    return first * dt, n * dt


def _check_resolution(resolution: float, option: str = "--resolution") -> None:
    if not (math.isfinite(resolution) and resolution > 0):
        raise ScenarioError(
            option, "resolution", f"must be a positive force [N], got {resolution!r}"
        )


def _check_jobs(jobs: int) -> None:
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ScenarioError("--jobs", "jobs", f"must be a positive integer, got {jobs!r}")


def _check_backend(scenario: Scenario, backend: str) -> None:
    from walker.runner import BACKENDS, make_backend

    if backend not in BACKENDS:
        raise BackendUnavailableError(
            f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}"
        )
    make_backend(backend, scenario)  # fail here, not in a worker, if it is not available


# -- the bound ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PushBound:
    """The LIPM limit for a short push in one direction at one time.

    Attributes:
        omega: the real robot's natural frequency sqrt(g / robot.com_height) [1/s].
        dcm_jump_m: the largest DCM jump fixed footsteps can absorb [m].
        force_n: the push force that makes that jump over the push duration [N].
        step_reach_m: reach of one adjusted step along the direction (0 if none is left) [m].
        time_left_s: time from the push to the landing of that step [s] (None if none).
        dcm_jump_with_step_m: the edge of the support polygon grown by the reach box times
            exp(-omega time_left) (along x or y: dcm_jump_m + step_reach_m exp(-omega time_left)) [m].
        force_with_step_n: the force for that jump [N].
    """

    omega: float
    dcm_jump_m: float
    force_n: float
    step_reach_m: float
    time_left_s: float | None
    dcm_jump_with_step_m: float
    force_with_step_n: float


def _ray_to_edge(polygon: SupportPolygon, origin: NDArray, u: NDArray) -> float:
    """Distance from ``origin`` (inside) along unit ``u`` to the polygon's boundary [m]."""
    along = polygon.normals @ u
    room = polygon.offsets - polygon.normals @ origin
    hits = room[along > 1e-12] / along[along > 1e-12]
    return float(max(0.0, hits.min())) if hits.size else math.inf


def _box_reach(half: NDArray, u: NDArray) -> float:
    """Distance from the centre of an axis-aligned box of half-sides ``half`` to its edge along u."""
    with np.errstate(divide="ignore"):
        return float(np.min(np.where(np.abs(u) > 1e-12, half / np.abs(u), np.inf)))


def push_bound(scenario: Scenario, direction_deg: float, time: float, duration: float) -> PushBound:
    """The LIPM bound for a ``duration``-second push in ``direction_deg`` starting at ``time``.

    Fixed footsteps: the support polygon at ``time`` (stance foot in single support, both feet when
    standing or in double support), measured from the planned ZMP (its centre) along the push.
    With one step: the next landing that step adjustment may still move (not within
    ``step_adjustment.lock_time`` of touch-down), its reach being the ``max_offset`` box along the
    push direction. This ignores the inward limit (``min_foot_separation``), so it is optimistic
    for pushes towards the stance foot.
    """
    g, r, sa = scenario.gait, scenario.robot, scenario.step_adjustment
    omega = omega_for_height(r.com_height)
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    steps = scenario.footstep_plan()
    sd, ssd = g.step_duration, g.single_support_duration
    phase = min(int(math.floor(time / sd + 1e-9)), steps.steps + 1)
    in_single = 1 <= phase <= steps.steps and time - phase * sd < ssd - 1e-9
    if in_single:
        stance = steps.support(phase)
        stance_yaw = steps.yaw_at_phase_start(phase, -int(steps.swing_side[phase - 1]))
        corners = foot_corners(stance, r.foot_length, r.foot_width, stance_yaw)
        origin = stance
    else:  # standing or double support: both feet, ZMP reference between them (midpoint)
        side_phase = min(phase + 1, steps.phases - 1) if 1 <= phase <= steps.steps else phase
        left = steps.foot_at_phase_start(side_phase, 1)
        right = steps.foot_at_phase_start(side_phase, -1)
        left_yaw = steps.yaw_at_phase_start(side_phase, 1)
        right_yaw = steps.yaw_at_phase_start(side_phase, -1)
        corners = np.vstack(
            [
                foot_corners(left, r.foot_length, r.foot_width, left_yaw),
                foot_corners(right, r.foot_length, r.foot_width, right_yaw),
            ]
        )
        origin = 0.5 * (left + right)
    jump = _ray_to_edge(SupportPolygon.from_points(corners), origin, u)
    # The next landing that can still be adjusted.
    # Computed whether or not the scenario enables step adjustment: what one step could add.
    reach, time_left = 0.0, None
    for k in range(max(phase, 1), steps.steps + 1):
        left_s = k * sd + ssd - time
        if left_s > sa.lock_time + 1e-9:
            # the reach box is the stance foot's (step adjustment works in its frame)
            yaw = steps.yaw_at_phase_start(k, -int(steps.swing_side[k - 1]))
            u_stance = u if yaw == 0.0 else rotation_2d(-yaw) @ u
            reach, time_left, stance_yaw = (
                _box_reach(np.asarray(sa.max_offset), u_stance),
                left_s,
                yaw,
            )
            break
    jump_step = jump
    if time_left is not None:
        # The catchable DCM errors: the support polygon grown by the step's reach box scaled by
        # exp(-omega time_left) (a Minkowski sum); for a push along x or y that is just
        # jump + reach exp(-omega time_left), obliquely it is a little more.
        hx, hy = np.asarray(sa.max_offset) * math.exp(-omega * time_left)
        box = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        if stance_yaw != 0.0:
            box = box @ rotation_2d(stance_yaw).T
        grown = (corners[:, None, :] + box[None, :, :]).reshape(-1, 2)
        jump_step = _ray_to_edge(SupportPolygon.from_points(grown), origin, u)
    scale = r.mass * omega / duration  # F = m omega jump / duration
    return PushBound(omega, jump, scale * jump, reach, time_left, jump_step, scale * jump_step)


# -- the search --------------------------------------------------------------------------------
def _replay(outcome: dict[int, bool], start: int, cap: int) -> tuple[int | None, int, int]:
    """The sequential search replayed over known outcomes (k -> survived).

    Returns (next k to simulate or None when done, lo, hi): lo survived, hi fell (when known).
    """
    k = start
    if k not in outcome:
        return k, -1, -1
    if outcome[k]:  # survived: double until a fall
        lo = k
        while True:
            if lo >= cap:
                return None, lo, -1  # survives the largest allowed push
            hi = min(2 * lo, cap)
            if hi not in outcome:
                return hi, lo, -1
            if not outcome[hi]:
                break
            lo = hi
    else:  # fell: halve until a survival
        hi = k
        while True:
            if hi == 0:
                return None, -1, 0  # falls without a push
            lo = hi // 2
            if lo not in outcome:
                return lo, -1, hi
            if outcome[lo]:
                break
            hi = lo
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mid not in outcome:
            return mid, lo, hi
        if outcome[mid]:
            lo = mid
        else:
            hi = mid
    return None, lo, hi


def _speculate(
    outcome: dict[int, bool], start: int, cap: int, n: int, skip: frozenset[int] = frozenset()
) -> list[int]:
    """The next ``n`` distinct forces the sequential search may ask for, breadth-first over its
    possible outcomes ("survive" first), leaving out those in ``skip`` (already running)."""
    queries: list[int] = []
    frontier = deque([outcome])
    pops = 0
    while frontier and len(queries) < n and pops < 64 * (n + len(skip)):
        known = frontier.popleft()
        pops += 1
        k = _replay(known, start, cap)[0]
        if k is None:
            continue
        if k not in queries and k not in skip:
            queries.append(k)
        frontier.append({**known, k: True})
        frontier.append({**known, k: False})
    return queries


def _pushed(scenario: Scenario, force: NDArray, time: float, duration: float) -> Scenario:
    push = Push(time=time, duration=duration, force=tuple(float(f) for f in force), point="com")
    return replace(scenario, pushes=(*scenario.pushes, push))


def _simulate(
    scenario: Scenario, force: NDArray, time: float, duration: float, backend: str
) -> tuple[bool, str, float | None]:
    """One fresh run with the extra push: (survived, status, fall time [s])."""
    from walker.runner import run

    summary = run(_pushed(scenario, force, time, duration), backend=backend).summary
    return summary["status"] == "ok", str(summary["status"]), summary["fall_time_s"]


@dataclass(frozen=True)
class ThresholdResult:
    """The largest push survived, in physical units and against the LIPM bound.

    Forces in [N], impulses in [N s], velocities in [m/s], DCM jumps in [m], times in [s].
    ``dcm_jump_m`` and the bounds use the real robot's omega (``robot.com_height``).
    ``sims`` counts the simulations started (speculative ones included); ``rounds`` the times the
    search had to wait for a result it needed next (equal to ``sims`` with one job).
    When the scenario falls even without the push (``falls_without_push``), there is no
    threshold: ``max_force_n`` and the quantities derived from it are None.
    """

    scenario: str
    backend: str
    direction_deg: float
    push_time_s: float
    duration_s: float
    resolution_n: float
    step_adjustment: bool
    feedback: bool
    max_force_n: float | None
    impulse_ns: float | None
    delta_v_mps: float | None
    dcm_jump_m: float | None
    omega_1ps: float
    bound_dcm_jump_m: float
    bound_force_n: float
    bound_dcm_jump_with_step_m: float
    bound_force_with_step_n: float
    fraction_of_bound: float | None
    fraction_of_bound_with_step: float | None
    survived_at_max: bool
    fell_at_max_plus_resolution: bool
    status_at_max_plus_resolution: str
    fall_time_at_max_plus_resolution_s: float | None
    falls_without_push: bool
    unpushed_fall_time_s: float | None
    sims: int
    rounds: int
    jobs: int
    wall_time_s: float
    overrides: tuple[str, ...] = ()
    # direction_deg is counter-clockwise from world +x (where the walk starts heading), also on
    # a turning gait, where the robot's own heading at push_time_s differs
    direction_frame: str = "world"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["overrides"] = list(self.overrides)
        return d


def find_threshold(
    scenario: Scenario,
    direction: str | float = "forward",
    *,
    time: float = 2.5,
    duration: float = 0.01,
    backend: str = "lipm",
    resolution: float = 1.0,
    jobs: int = 1,
    start_force: float = DEFAULT_START_FORCE_N,
    progress: Progress | None = None,
    overrides: tuple[str, ...] = (),
) -> ThresholdResult:
    """The largest horizontal push force (a multiple of ``resolution``) the scenario survives.

    Args:
        scenario: the experiment; the push is appended to its pushes.
        direction: forward/backward/left/right or degrees counter-clockwise from +x.
        time: push start [s]. duration: push length [s] (rounded to whole physics steps).
        backend: "lipm" or "mujoco". resolution: force lattice step [N].
        jobs: simulations run in parallel per round (the answer does not depend on it).
        start_force: first force of the doubling phase [N].
        progress: called with a one-line status after every round.
        overrides: the ``--set`` strings that made ``scenario`` (recorded in the result only).

    Raises:
        ScenarioError: bad direction, time, duration, resolution or jobs.
        WalkerError: the scenario survives the largest allowed push.
    """
    direction_deg = parse_direction(direction)
    time, duration = _check_push(scenario, time, duration)
    _check_resolution(resolution)
    _check_resolution(start_force, "--start")
    _check_jobs(jobs)
    _check_backend(scenario, backend)
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])

    def force_of(k: int) -> NDArray[np.float64]:
        return np.array([*(k * resolution * u), 0.0])

    start = max(1, int(round(start_force / resolution)))
    cap = int(MAX_FORCE_N // resolution)
    outcome: dict[int, bool] = {}
    detail: dict[int, tuple[str, float | None]] = {}
    wall0 = _time.perf_counter()
    sims = rounds = 0
    pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    running: dict[int, Future] = {}
    try:
        while True:
            needed = _replay(outcome, start, cap)[0]
            if needed is None or any(f is not None and f <= time for _, f in detail.values()):
                break  # done, or fell before the push began (then no force can matter)
            if pool is None:
                ok, status, fall_time = _simulate(
                    scenario, force_of(needed), time, duration, backend
                )
                outcome[needed], detail[needed] = ok, (status, fall_time)
                sims += 1
                rounds += 1
            else:
                # Keep every worker busy with what the sequential search may ask next; results of
                # speculations it never asks for are true outcomes too, so they cannot mislead it.
                free = jobs - len(running)
                for k in _speculate(outcome, start, cap, free, frozenset(running)):
                    running[k] = pool.submit(
                        _simulate, scenario, force_of(k), time, duration, backend
                    )
                    sims += 1
                wait(running.values(), return_when=FIRST_COMPLETED)
                for k in [k for k, f in running.items() if f.done()]:
                    ok, status, fall_time = running.pop(k).result()
                    outcome[k], detail[k] = ok, (status, fall_time)
                if needed in outcome:
                    rounds += 1
            if progress is not None:
                _, lo, hi = _replay(outcome, start, cap)
                span = (
                    f"[{lo * resolution:g}, {hi * resolution:g}] N"
                    if lo >= 0 and hi >= 0
                    else "bracketing"
                )
                progress(f"threshold: {sims} sims, {rounds} rounds, {span}")
    finally:
        if pool is not None:  # do not wait for speculations the search no longer needs
            pool.shutdown(wait=False, cancel_futures=True)
    early = [f for _, f in detail.values() if f is not None and f <= time]
    if early or _replay(outcome, start, cap)[1] < 0:  # fell before the push, or even at 0 N
        if 0 not in outcome:  # confirm with an unpushed run
            ok, status, fall_time = _simulate(scenario, force_of(0), time, duration, backend)
            outcome[0], detail[0] = ok, (status, fall_time)
            sims += 1
        if not outcome[0]:
            return _result(
                scenario, backend, direction_deg, time, duration, resolution, None, False,
                True, detail[0], sims, rounds, jobs, wall0, overrides,
            )  # fmt: skip
    _, lo, hi = _replay(outcome, start, cap)
    if hi < 0:
        raise WalkerError(
            f"the robot survives the largest push allowed ({MAX_FORCE_N:g} N) in {direction_deg:g} deg"
        )
    for k in (lo, lo + 1):  # both are in the search; verify anyway that they were simulated
        if k not in outcome:
            ok, status, fall_time = _simulate(scenario, force_of(k), time, duration, backend)
            outcome[k], detail[k] = ok, (status, fall_time)
            sims += 1
    return _result(
        scenario, backend, direction_deg, time, duration, resolution, float(lo * resolution),
        outcome[lo], not outcome[lo + 1], detail[lo + 1], sims, rounds, jobs, wall0, overrides,
    )  # fmt: skip


def _result(
    scenario: Scenario,
    backend: str,
    direction_deg: float,
    time: float,
    duration: float,
    resolution: float,
    max_force: float | None,
    survived: bool,
    fell_above: bool,
    above: tuple[str, float | None],
    sims: int,
    rounds: int,
    jobs: int,
    wall0: float,
    overrides: tuple[str, ...],
) -> ThresholdResult:
    bound = push_bound(scenario, direction_deg, time, duration)
    none = max_force is None
    impulse = None if none else max_force * duration
    delta_v = None if none else impulse / scenario.robot.mass
    return ThresholdResult(
        scenario=scenario.name,
        backend=backend,
        direction_deg=direction_deg,
        push_time_s=time,
        duration_s=duration,
        resolution_n=float(resolution),
        step_adjustment=scenario.step_adjustment.enabled,
        feedback=scenario.controller.feedback,
        max_force_n=max_force,
        impulse_ns=impulse,
        delta_v_mps=delta_v,
        dcm_jump_m=None if none else delta_v / bound.omega,
        omega_1ps=bound.omega,
        bound_dcm_jump_m=bound.dcm_jump_m,
        bound_force_n=bound.force_n,
        bound_dcm_jump_with_step_m=bound.dcm_jump_with_step_m,
        bound_force_with_step_n=bound.force_with_step_n,
        fraction_of_bound=None if none else max_force / bound.force_n,
        fraction_of_bound_with_step=None if none else max_force / bound.force_with_step_n,
        survived_at_max=bool(survived),
        fell_at_max_plus_resolution=bool(fell_above),
        status_at_max_plus_resolution=above[0],
        fall_time_at_max_plus_resolution_s=above[1],
        falls_without_push=none,
        unpushed_fall_time_s=above[1] if none else None,
        sims=sims,
        rounds=rounds,
        jobs=jobs,
        wall_time_s=_time.perf_counter() - wall0,
        overrides=tuple(overrides),
    )


# -- output ------------------------------------------------------------------------------------
def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to a temporary file beside ``path`` and rename it into place."""
    from walker.atomic import atomic_write_bytes

    atomic_write_bytes(Path(path), (json.dumps(data, indent=2) + "\n").encode())


def terminal_progress() -> Progress | None:
    """A progress line on stderr when it is a terminal; None (quiet) when piped."""
    if not sys.stderr.isatty():
        return None

    def show(line: str) -> None:
        sys.stderr.write("\r\033[K" + line)
        sys.stderr.flush()

    return show


def _end_progress(progress: Progress | None) -> None:
    if progress is not None:
        sys.stderr.write("\r\033[K")
        sys.stderr.flush()


def format_threshold(r: ThresholdResult) -> str:
    """Human lines about a threshold."""
    mode = (
        "feed-forward only"
        if not r.feedback
        else ("LQG + step adjustment" if r.step_adjustment else "LQG, fixed footsteps")
    )
    head = (
        f"{r.scenario} on {r.backend} ({mode}): push {r.direction_deg:g} deg at "
        f"t = {r.push_time_s:g} s for {r.duration_s * 1000:g} ms"
    )
    if r.max_force_n is None:
        return "\n".join(
            [
                head,
                f"  no threshold: the robot falls without any push (at t = "
                f"{r.unpushed_fall_time_s:g} s, {r.status_at_max_plus_resolution})",
                f"  LIPM bound, fixed footsteps: {r.bound_force_n:.0f} N",
                f"  {r.sims} simulations in {r.rounds} rounds, {r.wall_time_s:.1f} s",
            ]
        )
    ok = "yes" if r.survived_at_max else "NO"
    falls = "yes" if r.fell_at_max_plus_resolution else "NO"
    return "\n".join(
        [
            head,
            f"  max force {r.max_force_n:g} N (resolution {r.resolution_n:g} N): "
            f"impulse {r.impulse_ns:.3f} N s, delta v {r.delta_v_mps:.4f} m/s, "
            f"DCM jump {r.dcm_jump_m * 1000:.1f} mm (omega {r.omega_1ps:.3f} 1/s, robot.com_height)",
            f"  LIPM bound, fixed footsteps: {r.bound_force_n:.0f} N (DCM jump "
            f"{r.bound_dcm_jump_m * 1000:.1f} mm) -> {100 * r.fraction_of_bound:.1f}% of it",
            f"  LIPM bound with one adjusted step: {r.bound_force_with_step_n:.0f} N "
            f"(DCM jump {r.bound_dcm_jump_with_step_m * 1000:.1f} mm) -> "
            f"{100 * r.fraction_of_bound_with_step:.1f}% of it",
            f"  survives {r.max_force_n:g} N: {ok}; falls at {r.max_force_n + r.resolution_n:g} N: "
            f"{falls}",
            f"  {r.sims} simulations in {r.rounds} rounds, {r.wall_time_s:.1f} s with {r.jobs} job(s)",
        ]
    )


# -- the CLI subcommand ------------------------------------------------------------------------
def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="ten_steps", help="bundled name or .toml path")
    p.add_argument("--duration", type=float, default=0.01, help="push length [s] (default 0.01)")
    p.add_argument(
        "--backend", default="mujoco", help="mujoco (full body, default) or lipm (reduced model)"
    )
    p.add_argument("--jobs", type=int, default=1, help="simulations in parallel (default 1)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario field before the push, e.g. step_adjustment.enabled=true",
    )  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker threshold``."""
    p.description = (
        "Find the largest horizontal push a scenario survives (doubling, then bisection) and "
        "compare it with the LIPM bound."
    )
    _add_common(p)
    p.add_argument(
        "--direction", default="forward",
        help="forward, backward, left, right or degrees from +x, counter-clockwise (default forward)",
    )  # fmt: skip
    p.add_argument("--time", type=float, default=2.5, help="push start [s] (default 2.5)")
    p.add_argument("--resolution", type=float, default=1.0, help="force resolution [N] (default 1)")
    p.add_argument(
        "--start", type=float, default=DEFAULT_START_FORCE_N,
        help=f"first force tried [N] (default {DEFAULT_START_FORCE_N:g})",
    )  # fmt: skip
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the result here")


def run_command(args: argparse.Namespace) -> int:
    """``walker threshold``: print the threshold (and write it with --json); 0 on success."""
    from walker.scenario import load_scenario

    direction = parse_direction(args.direction)
    scenario = load_scenario(args.scenario, args.overrides)
    if args.json is not None and args.json.is_dir():
        raise ScenarioError("--json", "json", f"{args.json} is a directory, expected a file name")
    progress = terminal_progress()
    try:
        result = find_threshold(
            scenario,
            direction,
            time=args.time,
            duration=args.duration,
            backend=args.backend,
            resolution=args.resolution,
            jobs=args.jobs,
            start_force=args.start,
            progress=progress,
            overrides=tuple(args.overrides),
        )
    finally:
        _end_progress(progress)
    print(format_threshold(result))
    if args.json is not None:
        write_json_atomic(args.json, result.to_dict())
        print(f"  wrote {args.json}")
    return 0 if result.survived_at_max and result.fell_at_max_plus_resolution else 1


def cpu_jobs() -> int:
    """Usable CPUs (for defaults and tests)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1

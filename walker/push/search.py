"""The push-recovery threshold: the largest push a scenario survives, against the LIPM bound.

The search runs on a lattice of forces ``k * resolution`` (k a whole number, ``lattice``): it
doubles k from a start value until the robot falls, then bisects the last survive/fall bracket
until the two ends are one lattice step apart. Every simulation is the scenario with one extra
horizontal push, continued from one walk forked at the push unless ``fork=False``
(``executors``; the outcome is the same bit for bit). The answer therefore satisfies, by construction,
"a run at ``max_force_n`` survives and a run at ``max_force_n + resolution`` falls" (both runs are
part of the search and are reported).

With ``jobs > 1`` the workers are kept busy with the forces the sequential search could ask for
next (breadth-first over its possible outcomes, "survive" first); whenever a result arrives the
sequential search is replayed over everything known. Its answer is therefore identical to
``jobs = 1`` whatever the outcomes (even if they are not monotonic in the force), only it waits
for fewer results (``rounds``) at the price of some wasted simulations (``sims``).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from walker.errors import BackendUnavailableError, ScenarioError, WalkerError
from walker.push.bound import push_bound
from walker.push.executors import SearchRunner, simulate_lattice_push
from walker.push.lattice import next_force
from walker.scenario import Scenario

__all__ = [
    "DEFAULT_START_FORCE_N",
    "DIRECTIONS",
    "MAX_FORCE_N",
    "Progress",
    "SearchProgress",
    "ThresholdResult",
    "find_threshold",
    "parse_direction",
]

DIRECTIONS = {"forward": 0.0, "left": 90.0, "backward": 180.0, "right": 270.0}
MAX_FORCE_N = 1e5  # the largest push force component a scenario accepts [N]
DEFAULT_START_FORCE_N = 100.0  # first force of the doubling phase [N]


@dataclass(frozen=True)
class SearchProgress:
    """Where a threshold search stands after one of its rounds (what ``progress`` is told).

    Attributes:
        sims: simulations started, speculative ones included.
        rounds: results the search has waited for (one per force it asked for).
        rounds_left: once the threshold is bracketed, the bisection rounds still to come at most
            (ceil(log2(hi - lo)) on the lattice); None while doubling or halving.
        survived_n: the largest force survived below the smallest fall [N] (None if none yet).
        fell_n: the smallest force fallen at [N] (None if none yet).
    """

    sims: int
    rounds: int
    rounds_left: int | None
    survived_n: float | None
    fell_n: float | None


Progress = Callable[[SearchProgress], None]


# -- input -------------------------------------------------------------------------------------
def parse_direction(text: str | float, option: str = "--direction") -> float:
    """A direction word (forward, backward, left, right) or an angle from -360 to 360 degrees ->
    [0, 360) deg.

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
    if abs(value) > 360.0:  # a typo more likely than a second turn: say so, do not wrap it
        raise ScenarioError(
            option, "direction", f"must be an angle from -360 to 360 degrees, got {text!r}"
        )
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


# -- the search --------------------------------------------------------------------------------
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
    step_timing: bool = False
    # direction_deg is counter-clockwise from world +x (where the walk starts heading), also on
    # a turning gait, where the robot's own heading at push_time_s differs
    direction_frame: str = "world"
    # the simulations were forked at the push (False: each ran from t = 0; the same answer)
    forked: bool = True
    # the warm start the search began from (None: the cold start_force) [N]
    guess_n: float | None = None
    # its first step away from the guess [N] (doubled each time until the outcome changed)
    guess_step_n: float | None = None
    # a pushed walk that had recovered (``Walk.run_until_recovered``) stopped there, survived
    # (False: every survived walk ran to its end)
    until_recovered: bool = True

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
    fork: bool = True,
    guess_force: float | None = None,
    recover: bool = True,
    guess_step: float | None = None,
) -> ThresholdResult:
    """The largest horizontal push force (a multiple of ``resolution``) the scenario survives.

    Args:
        scenario: the experiment; the push is appended to its pushes.
        direction: forward/backward/left/right or degrees counter-clockwise from +x.
        time: push start [s]. duration: push length [s] (rounded to whole physics steps).
        backend: "lipm" or "mujoco". resolution: force lattice step [N].
        jobs: simulations run in parallel per round (the answer does not depend on it).
        start_force: first force of the doubling phase [N].
        progress: told a ``SearchProgress`` after every round.
        overrides: the ``--set`` strings that made ``scenario`` (recorded in the result only).
        fork: simulate the walk up to the push once per process and fork it for every force
            (``executors``); False runs every simulation from t = 0. The answer is the same.
        guess_force: a warm start, e.g. a neighbouring map cell's threshold [N]: tried first,
            then forces s, 2 s, 4 s, ... away until the outcome changes, then bisection
            (``lattice.replay_from``), s = ``guess_step``. The same answer as the cold search
            (from ``start_force``) whenever survival is monotone in the force; see
            ``walker.push.lattice``.
        guess_step: the warm start's first step s [N], rounded to the lattice, at least (and
            by default) one resolution. A larger one brackets a distant threshold in fewer
            simulations and a near one in more.
        recover: stop a pushed walk, survived, once it has recovered from the push (back on
            its plan for a step, ``Walk.run_until_recovered``) instead of simulating it to
            its end; False runs every one to its end (slower; for checks).

    Raises:
        ScenarioError: bad direction, time, duration, resolution, jobs, guess_force or
            guess_step (given without guess_force).
        WalkerError: the scenario survives the largest allowed push.
    """
    direction_deg = parse_direction(direction)
    time, duration = _check_push(scenario, time, duration)
    _check_resolution(resolution)
    _check_resolution(start_force, "--start")
    _check_jobs(jobs)
    _check_backend(scenario, backend)
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    start = max(1, int(round(start_force / resolution)))
    cap = int(MAX_FORCE_N // resolution)
    guess, step = _warm_start(guess_force, guess_step, resolution)
    search = _Search(start, cap, guess, step)
    wall0 = _time.perf_counter()
    simulate = partial(
        simulate_lattice_push, scenario, u, resolution, time, duration, backend, fork, recover
    )
    runner = SearchRunner(simulate, jobs)
    with runner:
        search.run(runner, time, resolution, progress)
    outcome, detail, rounds = search.outcome, search.detail, search.rounds
    if _falls_unpushed(search, runner, time):
        return _result(
            scenario, backend, direction_deg, time, duration, resolution, None, False,
            True, detail[0], runner.sims, rounds, jobs, wall0, overrides, fork,
            guess_force, recover, step,
        )  # fmt: skip
    lo = _verified_bracket(search, runner, direction_deg)
    return _result(
        scenario, backend, direction_deg, time, duration, resolution, float(lo * resolution),
        outcome[lo], not outcome[lo + 1], detail[lo + 1], runner.sims, rounds, jobs, wall0,
        overrides, fork, guess_force, recover, step,
    )  # fmt: skip


def _falls_unpushed(search: _Search, runner: SearchRunner, time: float) -> bool:
    """Whether the walk falls without any push: when a walk fell before the push began at
    ``time``, or the search found no force survived (not even 0 N), an unpushed run (already
    in the search, or run here) decides."""
    early = [f for _, f in search.detail.values() if f is not None and f <= time]
    if early or search.next()[1] < 0:  # fell before the push, or even at 0 N
        if 0 not in search.outcome:  # confirm with an unpushed run
            search.record(0, runner.run_here(0))
        if not search.outcome[0]:
            return True
    return False


def _verified_bracket(search: _Search, runner: SearchRunner, direction_deg: float) -> int:
    """The threshold's lattice index lo: lo survived and lo + 1 fell, both simulated (run here
    if the search somehow did not). Refuses a scenario that survives the largest push allowed."""
    _, lo, hi = search.next()
    if hi < 0:
        raise WalkerError(
            f"the robot survives the largest push allowed ({MAX_FORCE_N:g} N) in {direction_deg:g} deg"
        )
    for k in (lo, lo + 1):  # both are in the search; verify anyway that they were simulated
        if k not in search.outcome:
            search.record(k, runner.run_here(k))
    return lo


def _warm_start(
    guess_force: float | None, guess_step: float | None, resolution: float
) -> tuple[int | None, int]:
    """The warm start on the lattice: (the guess's k, None for a cold search; the first step
    away from it, at least 1). Refuses a negative or non-finite guess or step, and a step
    without a guess."""
    guess, step = None, 1
    if guess_step is not None and guess_force is None:
        raise ScenarioError(
            "guess_step", "guess_step", "is the warm start's first step: needs guess_force"
        )
    if guess_force is not None:
        if not (math.isfinite(guess_force) and guess_force >= 0):
            raise ScenarioError(
                "guess_force", "guess_force", f"must be a force >= 0 [N], got {guess_force!r}"
            )
        guess = int(round(guess_force / resolution))
        if guess_step is not None:
            if not (math.isfinite(guess_step) and guess_step >= 0):
                raise ScenarioError(
                    "guess_step", "guess_step", f"must be a force >= 0 [N], got {guess_step!r}"
                )
            step = max(1, int(round(guess_step / resolution)))
    return guess, step


@dataclass
class _Search:
    """A search's lattice and what it knows: the outcome (survived) and (status, fall time) of
    every force index simulated, and the rounds it has waited for.

    ``next`` is ``lattice.next_force`` over what is known: (the index needed next, None when
    done; the largest survived index below the smallest fall; that fall), -1 where unknown."""

    start: int
    cap: int
    guess: int | None
    step: int
    outcome: dict[int, bool] = field(default_factory=dict)
    detail: dict[int, tuple[str, float | None]] = field(default_factory=dict)
    rounds: int = 0

    def next(self) -> tuple[int | None, int, int]:
        return next_force(self.outcome, self.start, self.cap, self.guess, self.step)

    def record(self, k: int, result: tuple[bool, str, float | None]) -> None:
        ok, status, fall_time = result
        self.outcome[k], self.detail[k] = ok, (status, fall_time)

    def run(
        self, runner: SearchRunner, time: float, resolution: float, progress: Progress | None
    ) -> None:
        """Ask ``runner`` for forces until the search is done, or a walk fell before the push
        began at ``time`` (then no force can matter); ``progress`` is told after every round."""
        while True:
            needed = self.next()[0]
            if needed is None or any(f is not None and f <= time for _, f in self.detail.values()):
                break  # done, or fell before the push began (then no force can matter)
            advanced = runner.advance(
                self.outcome, self.start, self.cap, needed, self.guess, self.step
            )
            for k, result in advanced.items():
                self.record(k, result)
            if needed in self.outcome:
                self.rounds += 1
            if progress is not None:
                progress(self._progress(runner, resolution))

    def _progress(self, runner: SearchRunner, resolution: float) -> SearchProgress:
        """Where the search stands: the bracket in [N] and, once bracketed, the rounds left."""
        _, lo, hi = self.next()
        bracketed = lo >= 0 and hi >= 0
        return SearchProgress(
            sims=runner.sims,
            rounds=self.rounds,
            rounds_left=math.ceil(math.log2(hi - lo)) if bracketed else None,
            survived_n=lo * resolution if lo >= 0 else None,
            fell_n=hi * resolution if hi >= 0 else None,
        )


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
    fork: bool,
    guess_force: float | None,
    recover: bool,
    guess_step: int,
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
        step_timing=scenario.step_adjustment.timing,
        forked=fork,
        until_recovered=recover,
        guess_n=None if guess_force is None else float(guess_force),
        guess_step_n=None if guess_force is None else float(guess_step * resolution),
    )

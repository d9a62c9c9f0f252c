"""walker benchmarks: the closed loop against bare mj_step, in one process run.

    python benchmarks/run.py [--json FILE] [--long-steps 200]

Every figure that matters is a ratio measured in the same run (these machines are shared and
noisy): the full-body loop's wall time over bare ``mj_step`` of the same model for the same
simulated time, the second bundled robot's (the humanoid's) ten-step walk per simulated second
over the biped's, the 200-step walk's cost per simulated second over the ten-step walk's (each
over bare ``mj_step`` timed beside it, as the two run minutes apart), the
threshold search with ``--jobs 2`` over ``--jobs 1``, one full-body threshold search forked at the
push over the same from t = 0, a small full-body map with survived runs stopped at recovery over
the same with ``--full-runs``, and that map on a local Ray over worker processes (with its cells
per second). Two figures say what bounds the first and the last of those: the loop's floor
(per tick only the calls the layering makes through Python, no control logic) over bare
``mj_step``, and a local Ray's fixed start and stop, timed apart. The loop and its floor are
measured for both bundled robots, each against its own model's ``mj_step``. The compiled kernels'
cost is timed apart too: the first ``walker run`` after install (an empty kernel cache: numba
compiles) over a cached one, and the same run under ``WALKER_NO_JIT=1``. Wall times are medians
over repeats, the push searches' single runs.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import threading
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np

import walker
from walker.interfaces import RobotDescription
from walker.robot_model import load_robot_model
from walker.sim import mujoco_backend as mb
from walker.sim.mujoco_model import compile_robot
from walker.versions import machine

REPEATS = 3


class _Clock:
    """Accumulates wall time per named part of the loop.

    Everything inside the "setup" part (building the backend, settling the robot on its servos,
    planning the walk, predicting the planned motion's momentum) counts as setup only, so that
    the settle's mj_steps are not taken for the loop's physics.
    """

    def __init__(self) -> None:
        self.total = defaultdict(float)
        self._in_setup = False

    @contextmanager
    def part(self, name: str):
        # the stance's settle runs its mj_step on a second thread, inside the walk's setup
        if self._in_setup or threading.current_thread() is not threading.main_thread():
            yield
            return
        self._in_setup = name == "setup"
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.total[name] += time.perf_counter() - t0
            self._in_setup = False

    def wrap(self, owner, attr: str, name: str):
        original = getattr(owner, attr)

        def timed(*args, **kwargs):
            with self.part(name):
                return original(*args, **kwargs)

        setattr(owner, attr, timed)
        return original


def _instrumented_run(scenario, backend: str) -> tuple[dict, dict]:
    """One run with its per-part wall time (includes the timers' own small cost)."""
    from walker import runner
    from walker.control import controller as ctl
    from walker.control.estimator import DcmEstimator
    from walker.fullbody import backend as fb
    from walker.fullbody import stabilizer as st
    from walker.kinematics import whole_body

    clock = _Clock()
    preview_s = [0.0]
    restore = [
        # the walk's construction: the backend, the controller, the preview, the settle's wait
        (runner.Walk, "__init__", clock.wrap(runner.Walk, "__init__", "setup")),
        (mb.MujocoRobot, "sensors", clock.wrap(mb.MujocoRobot, "sensors", "robot_io")),
        (mb.MujocoRobot, "apply", clock.wrap(mb.MujocoRobot, "apply", "robot_io")),
        # the momentum preview: the plan's motion run through the IK once, before the walk (as
        # setup, so its IK calls are not the loop's; its own time is reported apart)
        (fb.FullBodyBackend, "predicted_zmp_offsets", _wrap_preview(fb.FullBodyBackend, preview_s)),
        (mujoco, "mj_step", clock.wrap(mujoco, "mj_step", "physics")),
        (fb.FullBodyBackend, "measure", clock.wrap(fb.FullBodyBackend, "measure", "sensing")),
        # on the full body only the filters' transient: their steady step is in the control tick
        (DcmEstimator, "update", clock.wrap(DcmEstimator, "update", "estimation")),
        (ctl.WalkingController, "_adjust", clock.wrap(ctl.WalkingController, "_adjust", "step_adjustment")),
        (ctl.WalkingController, "update", clock.wrap(ctl.WalkingController, "update", "controller")),
        (whole_body.CommandKinematics, "track", clock.wrap(whole_body.CommandKinematics, "track", "ik")),
        (st.Stabilizer, "update", clock.wrap(st.Stabilizer, "update", "stabilizer")),
        (fb.FullBodyBackend, "step", clock.wrap(fb.FullBodyBackend, "step", "backend_step")),
    ]  # fmt: skip
    try:
        _forget_process_memos()  # as a fresh process: the prediction is timed (as setup)
        t0 = time.perf_counter()
        result = walker.run(scenario, backend)
        wall = time.perf_counter() - t0
    finally:
        for owner, attr, original in reversed(restore):
            setattr(owner, attr, original)
    ticks = result.log["time"].size
    t = clock.total
    per_tick = {
        "physics": t["physics"],
        "sensing": t["sensing"],
        "estimation": t["estimation"],
        "step_adjustment": t["step_adjustment"],
        "lqg_and_planning": t["controller"] - t["estimation"] - t["step_adjustment"],
        "ik": t["ik"],
        "stabilizer": t["stabilizer"] - t["ik"],
        "robot_io": t["robot_io"],
        "backend_other": t["backend_step"] - t["physics"] - t["stabilizer"] - t["robot_io"],
    }
    loop = wall - t["setup"]
    per_tick["runner_and_logging"] = loop - t["controller"] - t["backend_step"] - t["sensing"]
    per_tick = {k: 1e6 * v / ticks for k, v in per_tick.items()}
    return result.summary, per_tick | {
        "wall_s": wall,
        "setup_s": t["setup"],
        "preview_s": preview_s[0],
    }


def _wrap_preview(owner, total: list[float]):
    """Time ``owner.predicted_zmp_offsets`` into ``total[0]``; returns what it replaced."""
    original = owner.predicted_zmp_offsets

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - t0

    owner.predicted_zmp_offsets = timed
    return original


def _bare_model(robot: str, dt: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """``robot``'s own model at walker's physics step ``dt`` [s] (the file's timestep may differ:
    the humanoid's is 2 ms), reset to its home keyframe, controls and all."""
    model = compile_robot(load_robot_model(robot), dt)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    return model, data


def _bare_mj_step_seconds(sim_time: float, robot: str = "biped", dt: float = 0.001) -> float:
    """Wall time of plain mj_step on ``robot``'s model at walker's ``dt``, holding the home
    keyframe's controls, for sim_time. The biped stands on them; the humanoid's servos are too
    soft to hold it without the gravity torques walker adds, so it sinks to the floor and lies
    there (its steps cost about what a standing robot's do: its contacts are as many)."""
    model, data = _bare_model(robot, dt)
    n = int(round(sim_time / model.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def _python_floor_seconds(
    sim_time: float, controller, robot_name: str = "biped", dt: float = 0.001
) -> tuple[float, dict]:
    """Wall time of the loop's floor for ``sim_time``: per control tick only the calls the layering
    makes through Python whatever the control logic (docs/speed.md: why 2.5x bare mj_step is out
    of reach in Python), on the same scene, holding the home targets:

    - physics: one ``mj_step(model, data, nstep)``;
    - sensing: copies of qpos, qvel, the sensors and the base rotation;
    - estimation: the controller's ``DcmEstimator`` update, in its steady state (both planes in
      one product, as once the filters' covariances have converged);
    - stabilizer: the measured forward kinematics, gravity torques, the two soles' Jacobians;
    - ik: the one warm-started IK step (``WholeBodyIK.track_arrays``) on fixed targets;
    - command: writing the actuators' controls.

    No plan, no LQR, no contact logic, no pushes, no log: a controller that did nothing else
    would cost this. ``controller`` is the scenario's ``controller`` section (its tick and its
    filters' noise). Returns the wall time [s] and each part's time per tick [us]."""
    from walker.control.estimator import DcmEstimator
    from walker.control.lipm import LipmModel, omega_for_height
    from walker.fullbody.stabilizer import Stabilizer
    from walker.kinematics.ik import IDENTITY_ROTATION
    from walker.kinematics.whole_body import CommandKinematics

    robot = load_robot_model(robot_name)
    model, data = _bare_model(robot_name, dt)
    control_dt = controller.control_dt
    nstep = int(round(control_dt / model.opt.timestep))
    ticks = int(round(sim_time / control_dt))
    kinematics = CommandKinematics(robot)
    fk = Stabilizer(RobotDescription.from_model(robot), kinematics, control_dt).fk
    ik = kinematics.ik
    left, right = np.array([0.0, 0.05, 0.0]), np.array([0.0, -0.05, 0.0])
    kinematics.stance(left, right)
    com = np.array([0.0, 0.0, kinematics.com_height])
    lipm = LipmModel.create(omega_for_height(controller.com_height), control_dt)
    estimator = DcmEstimator(
        lipm, controller.process_noise_std, controller.measurement_noise_std, np.zeros(2),
        controller.initial_std,
    )  # fmt: skip
    z, u = np.zeros(2), np.zeros(2)
    for _ in range(ticks):  # the covariance's transient, before the clock starts
        if all(estimator.steady):
            break
        estimator.update(z, z, u)
    else:
        raise RuntimeError("the floor's Kalman filters did not reach their steady state")
    estimator.update(z, z, u)  # the first steady tick hands both planes to one product
    ctrl = data.ctrl.copy()
    base = model.body(robot.base_body).id
    parts = dict.fromkeys(("physics", "sensing", "estimation", "stabilizer", "ik", "command"), 0.0)
    clock = time.perf_counter
    t0 = clock()
    for _ in range(ticks):
        a = clock()
        mujoco.mj_step(model, data, nstep)
        b = clock()
        qpos, _qvel, _sensors = data.qpos.copy(), data.qvel.copy(), data.sensordata.copy()
        rotation = data.xmat[base].reshape(3, 3).copy()
        c = clock()
        estimator.update(z, z, u)
        d = clock()
        fk.update(qpos[:3], rotation, qpos[7:])
        fk.gravity()
        fk.sole_jacobian(0)
        fk.sole_jacobian(1)
        e = clock()
        ik.track_arrays(com, left, IDENTITY_ROTATION, right, IDENTITY_ROTATION, IDENTITY_ROTATION)
        f = clock()
        data.ctrl[:] = ctrl
        g = clock()
        for name, span in zip(parts, (b - a, c - b, d - c, e - d, f - e, g - f), strict=True):
            parts[name] += span
    wall = clock() - t0
    return wall, {k: 1e6 * v / ticks for k, v in parts.items()}


# Per-process memos a fresh process fills once whatever it walks (by ``load_scenario``, or the
# versions and machine a summary records): kept, as the imports and the kernels' load are
PROCESS_MEMOS = frozenset({
    "walker.robot_model._load",
    "walker.feasibility._planned_extensions",
    "walker.guards.check_model_consistency",
    "walker.versions._versions",
    "walker.versions._machine",
})  # fmt: skip


def walk_memos() -> dict[str, object]:
    """Every functools memo in walker's loaded modules but ``PROCESS_MEMOS``, by qualified name:
    what a walk computes and remembers (the LIPM's matrix exponential, the Riccati solution, the
    Kalman transient, the support polygons' hulls, the COM planner's systems, the swing
    splines, ...)."""
    found = {}
    for name, module in list(sys.modules.items()):
        if name != "walker" and not name.startswith("walker."):
            continue
        for attr, value in vars(module).items():
            qualified = f"{name}.{attr}"
            if hasattr(value, "cache_clear") and hasattr(value, "cache_info"):
                if getattr(value, "__module__", name) == name and qualified not in PROCESS_MEMOS:
                    found[qualified] = value
    return found


def _forget_process_memos() -> None:
    """Drop what ``walker.run`` remembers per process, so a run here costs what one in a fresh
    process (after ``load_scenario``) does: the momentum preview's prediction and every memo of
    ``walk_memos``."""
    from walker.fullbody import preview

    preview._CACHE.clear()
    for memo in walk_memos().values():
        memo.cache_clear()


def _timed_run(scenario, backend: str) -> tuple[dict, float]:
    """One run's wall time, as a fresh process's: what walker keeps per process (the momentum
    preview's prediction, a push map's cells share it; the memoised LIPM discretisation, Riccati
    solutions and spline pieces) is dropped first, so every run pays for it."""
    _forget_process_memos()
    t0 = time.perf_counter()
    r = walker.run(scenario, backend)
    return r.summary, time.perf_counter() - t0


def _long_walk_child(steps: int) -> None:
    """Subprocess: a long full-body walk; prints its timing, bare ``mj_step``'s for the same
    simulated time (the mean of one just before and one just after it: the host's speed drifts
    over minutes, so the long walk is compared with the ten-step one as ratios to their own bare
    ``mj_step``) and peak RSS as JSON. A one-step walk first loads the compiled kernels from the
    cache, as the parent's warm runs do for the ten-step walk."""
    _timed_run(walker.load_scenario("ten_steps", ["gait.steps=1"]), "mujoco")
    s = walker.load_scenario("ten_steps", [f"gait.steps={steps}"])
    sim_time = s.walk_time  # about the walk's; bare is taken per second
    before = _bare_mj_step_seconds(sim_time, "biped", s.simulation.dt) / sim_time
    summary, wall = _timed_run(s, "mujoco")
    after = _bare_mj_step_seconds(sim_time, "biped", s.simulation.dt) / sim_time
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"status": summary["status"], "sim_time_s": summary["sim_time_s"],
                      "wall_s": wall, "bare_s": 0.5 * (before + after) * summary["sim_time_s"],
                      "peak_rss_mb": rss_kb / 1024.0}))  # fmt: skip


def _warm_cell_worker() -> None:
    """What a Ray worker imports for its first cell (cloudpickled by value from this script)."""
    from filterpy.kalman import KalmanFilter  # noqa: F401

    import walker.push.executors  # noqa: F401
    import walker.runner  # noqa: F401


def _ray_start_child(jobs: int) -> None:
    """Prints the fixed cost of a map on a local Ray [s] as JSON: importing Ray, starting it with
    ``jobs`` CPUs as ``walker map --executor ray`` does, one first task per CPU (a fresh worker
    imports walker), and stopping it. The driver's own imports, which a map with worker processes
    makes too, are done before the clock starts."""
    from walker.push import executors

    t0 = time.perf_counter()
    with executors.cell_pool("ray", jobs) as pool:
        for _, value in executors.run_cells(_warm_cell_worker, jobs, lambda i: (), pool):
            if isinstance(value, executors.CellFailure):
                raise RuntimeError(value.reason)
    # Ray stops in a thread (a map's process waits for it at exit): wait for it here, timed
    executors._join_ray_shutdowns()
    print(json.dumps({"ray_start_s": time.perf_counter() - t0}))


def _ray_start_seconds(jobs: int) -> float:
    out = subprocess.run(
        [sys.executable, __file__, "--child-ray-start", str(jobs)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])["ray_start_s"]


def _threshold_wall(jobs: int) -> tuple[float, float]:
    """One lipm threshold search as a command: its wall time and the search's own [s] (the
    ``wall_time_s`` it records: the simulations, without the process start and its imports)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "walker.cli", "threshold", "ten_steps", "--backend", "lipm",
               "--angle", "0", "--resolution", "5", "--jobs", str(jobs), "--out", d]  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        search = json.loads((Path(d) / "threshold.json").read_text())["wall_time_s"]
    return wall, search


def _first_run() -> dict:
    """The first full-body run after install against a cached one: ``walker run ten_steps`` in
    fresh processes, with an empty kernel cache (numba compiles every kernel), then with the cache
    that run filled, then with ``WALKER_NO_JIT=1`` (the same code interpreted)."""
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        env = os.environ | {"NUMBA_CACHE_DIR": str(Path(d) / "cache")}
        env.pop("WALKER_NO_JIT", None)
        cmd = [sys.executable, "-m", "walker.cli", "run", "ten_steps", "--no-plots",
               "--out", str(Path(d) / "out")]  # fmt: skip

        def timed(environment: dict) -> float:
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=environment)
            return time.perf_counter() - t0

        first = timed(env)
        cached = statistics.median(timed(env) for _ in range(2))
        no_jit = timed(env | {"WALKER_NO_JIT": "1"})
    return {"first_run_s": first, "cached_run_s": cached, "first_minus_cached_s": first - cached,
            "no_jit_run_s": no_jit}  # fmt: skip


def _walker_wall(args: list[str], cwd: Path | None = None) -> float:
    """Wall time of one ``walker`` command in a fresh process [s]."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "walker.cli", *args], check=True, capture_output=True,
                   cwd=cwd)  # fmt: skip
    return time.perf_counter() - t0


# One forward full-body search at t = 2.5 s, coarse enough to take seconds, not minutes.
FULL_BODY_SEARCH = ["threshold", "ten_steps", "--backend", "mujoco", "--direction", "forward",
                    "--time", "2.5", "--resolution", "100"]  # fmt: skip
# A small full-body map: 4 ablations x 4 directions x 1 phase = 16 cells, enough work that the
# local Ray's fixed start and stop (``map_ray_minus_processes_s``, reported apart) do not
# dominate its wall time.
SMALL_MAP = ["map", "ten_steps", "--backend", "mujoco", "--directions", "4", "--phases", "1",
             "--resolution", "100", "--jobs", "2"]  # fmt: skip


MAP_REPEATS = 2  # the small map per executor, interleaved


def _small_map(args: list[str], out: Path) -> tuple[float, dict]:
    """``SMALL_MAP`` with ``args``: its wall time [s] and its cells by (ablation, time, direction)."""
    wall = _walker_wall([*SMALL_MAP, *args, "--out", str(out)])
    cells = json.loads((out / "map.json").read_text())["cells"]
    return wall, {(c["ablation"], c["push_time_s"], c["direction_deg"]): c for c in cells}


def _forces(cells: dict) -> dict:
    return {k: c["max_force_n"] for k, c in cells.items()}


def _fork_and_maps() -> dict:
    """The fork's and the maps' figures: forked over cold, cells per second, Ray over processes."""
    import importlib.util
    import tempfile

    out: dict = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        forked = _walker_wall([*FULL_BODY_SEARCH, "--json", str(tmp / "f.json")])
        cold = _walker_wall([*FULL_BODY_SEARCH, "--no-fork", "--json", str(tmp / "c.json")])
        f, c = (json.loads((tmp / n).read_text()) for n in ("f.json", "c.json"))
        out["threshold_forked_wall_s"], out["threshold_cold_wall_s"] = forked, cold
        out["threshold_forked_over_cold"] = forked / cold
        # the same over the searches' own time (``wall_time_s``: without the process start and
        # imports, a fixed ~2 s that both commands pay and that forking cannot save)
        out["threshold_search_forked_s"] = f["wall_time_s"]
        out["threshold_search_cold_s"] = c["wall_time_s"]
        out["threshold_search_forked_over_cold"] = f["wall_time_s"] / c["wall_time_s"]
        out["threshold_forked_equals_cold"] = f["max_force_n"] == c["max_force_n"]
        out["threshold_sims"] = f["sims"]
        # the map with worker processes and on a local Ray, interleaved, twice: the machine's
        # load drifts over a minute (one such pair measured 1.10, the next 1.24)
        ray = importlib.util.find_spec("ray") is not None
        walls: dict[str, list[float]] = {"processes": [], "ray": []}
        maps: dict[str, dict] = {}
        for i in range(MAP_REPEATS):
            for executor in ("processes", "ray") if ray else ("processes",):
                wall, cells = _small_map(["--executor", executor], tmp / f"{executor}{i}")
                walls[executor].append(wall)
                maps.setdefault(executor, cells)
        wall = statistics.median(walls["processes"])
        cells = maps["processes"]
        out["map_cells"], out["map_processes_wall_s"] = len(cells), wall
        out["map_processes_walls_s"] = walls["processes"]
        out["map_cells_per_s"] = len(cells) / wall
        out["map_sims"] = sum(c["sims"] for c in cells.values())
        # every survived push simulated to the end of the walk: what stopping at recovery saves
        full, full_cells = _small_map(["--full-runs"], tmp / "full")
        out["map_full_runs_wall_s"] = full
        out["map_recovered_over_full_runs"] = wall / full
        out["map_recovered_equals_full_runs"] = _forces(full_cells) == _forces(cells)
        if not ray:
            out["map_ray_over_processes"] = None
            out["map_ray_note"] = "ray is not installed (pip install 'walker[cluster]')"
        else:
            ray_wall = statistics.median(walls["ray"])
            out["map_ray_wall_s"] = ray_wall  # with the local Ray's start and stop
            out["map_ray_walls_s"] = walls["ray"]
            out["map_ray_over_processes"] = ray_wall / wall
            out["map_ray_over_processes_each"] = [
                r / p for r, p in zip(walls["ray"], walls["processes"], strict=True)
            ]
            out["map_ray_minus_processes_s"] = ray_wall - wall  # Ray's start, stop and imports
            # Ray's fixed cost measured apart (import, start, first tasks' imports, stop), and
            # the map on Ray less it over the map on processes: what the cells themselves cost
            start = statistics.median(_ray_start_seconds(2) for _ in range(MAP_REPEATS))
            out["map_ray_fixed_s"] = start
            out["map_ray_less_fixed_over_processes"] = (ray_wall - start) / wall
            out["map_ray_equals_processes"] = _forces(maps["ray"]) == _forces(cells)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--long-steps", type=int, default=200)
    p.add_argument("--child-long-walk", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--child-ray-start", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child_ray_start is not None:
        _ray_start_child(args.child_ray_start)
        return 0
    if args.child_long_walk is not None:
        _long_walk_child(args.child_long_walk)
        return 0

    ten = walker.load_scenario("ten_steps")
    humanoid = walker.load_scenario("humanoid_ten_steps")
    robots = {"biped": ten, "humanoid": humanoid}
    for scenario in robots.values():  # warm: the kernels' load is timed apart (_first_run)
        walker.run(scenario, "mujoco")
    # full body, ten steps, each robot: the loop vs bare mj_step of the same model, medians over
    # repeats, interleaved
    # and the floor (only the calls the layering makes through Python) right after each run:
    # the host's speed drifts over minutes, so the loop over the floor is the median of each
    # repeat's ratio of the two, timed side by side
    walls: dict[str, list[float]] = {name: [] for name in robots}
    bares: dict[str, list[float]] = {name: [] for name in robots}
    floor_runs: dict[str, list[tuple[float, dict]]] = {name: [] for name in robots}
    floor_bares: dict[str, list[float]] = {name: [] for name in robots}
    summaries: dict[str, dict] = {}
    for _ in range(REPEATS):
        for name, scenario in robots.items():
            summaries[name], wall = _timed_run(scenario, "mujoco")
            walls[name].append(wall)
            t, dt = summaries[name]["sim_time_s"], scenario.simulation.dt
            bares[name].append(_bare_mj_step_seconds(t, name, dt))
            floor_runs[name].append(_python_floor_seconds(t, scenario.controller, name, dt))
            floor_bares[name].append(_bare_mj_step_seconds(t, name, dt))
    summary, humanoid_summary = summaries["biped"], summaries["humanoid"]
    sim_time = summary["sim_time_s"]
    loop_s, bare_s = statistics.median(walls["biped"]), statistics.median(bares["biped"])
    humanoid_s = statistics.median(walls["humanoid"])
    humanoid_bare_s = statistics.median(bares["humanoid"])
    breakdowns = {name: _instrumented_run(s, "mujoco")[1] for name, s in robots.items()}
    breakdown = breakdowns["biped"]
    floors: dict[str, dict] = {}
    for name in robots:
        floor = floor_runs[name]
        floor_s = statistics.median(w for w, _ in floor)
        floors[name] = {
            "wall_s": floor_s,
            "vs_mj_step": floor_s / statistics.median(floor_bares[name]),
            "per_tick_us": min(floor, key=lambda r: abs(r[0] - floor_s))[1],
            # each repeat's whole run over the floor timed after it
            "loop_over": statistics.median(
                w / f for w, (f, _) in zip(walls[name], floor, strict=True)
            ),
        }
    floor_parts = floors["biped"]["per_tick_us"]
    # lipm
    lipm = [_timed_run(ten, "lipm")[1] for _ in range(REPEATS)]
    # the long walk, in a child process so its peak RSS is its own
    out = subprocess.run(
        [sys.executable, __file__, "--child-long-walk", str(args.long_steps)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    long_walk = json.loads(out.stdout.strip().splitlines()[-1])
    cost_ten = loop_s / bare_s  # each walk's cost over bare mj_step of its own minutes
    cost_long = long_walk["wall_s"] / long_walk["bare_s"]
    raw_ratio = (long_walk["wall_s"] / long_walk["sim_time_s"]) / (loop_s / sim_time)
    # threshold search, jobs 1 vs 2
    thr_runs = {j: [_threshold_wall(j) for _ in range(2)] for j in (1, 2)}
    thr = {f"jobs{j}": statistics.median(w for w, _ in runs) for j, runs in thr_runs.items()}
    thr_search = {f"jobs{j}": statistics.median(s for _, s in r) for j, r in thr_runs.items()}
    first_run = _first_run()
    push = _fork_and_maps()  # once each: about a minute and a half here
    results = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": {
            "python": platform.python_version(),
            "cpus": len(__import__("os").sched_getaffinity(0)),
            "platform": platform.platform(),
            **machine(),  # the CPU and its BLAS kernels (walker.versions)
            "mujoco": mujoco.__version__,
        },  # fmt: skip
        "ten_steps_sim_time_s": sim_time,
        "ten_steps_status": summary["status"],
        "loop_wall_s": loop_s,
        "bare_mj_step_wall_s": bare_s,
        "loop_vs_mj_step_ratio": loop_s / bare_s,
        # the humanoid's ten steps per simulated second over the biped's (target <= 1.5)
        "humanoid_ten_steps_status": humanoid_summary["status"],
        "humanoid_ten_steps_sim_time_s": humanoid_summary["sim_time_s"],
        "humanoid_loop_wall_s": humanoid_s,
        "humanoid_cost_ratio": (humanoid_s / humanoid_summary["sim_time_s"]) / (loop_s / sim_time),
        # each robot's whole run (setup included) over bare mj_step of its own model (target <= 5)
        "humanoid_bare_mj_step_wall_s": humanoid_bare_s,
        "humanoid_loop_vs_mj_step_ratio": humanoid_s / humanoid_bare_s,
        # the same without the setup (backend, settle, plan, preview), the per-tick loop alone
        "loop_without_setup_vs_mj_step_ratio": (loop_s - breakdown["setup_s"]) / bare_s,
        "humanoid_loop_without_setup_vs_mj_step_ratio": (
            humanoid_s - breakdowns["humanoid"]["setup_s"]
        )
        / humanoid_bare_s,
        # the whole run over the Python floor of the same robot timed beside it (target <= 1.6)
        "loop_vs_python_floor_ratio": floors["biped"]["loop_over"],
        "humanoid_loop_vs_python_floor_ratio": floors["humanoid"]["loop_over"],
        "humanoid_per_tick_us": {
            k: v
            for k, v in breakdowns["humanoid"].items()
            if k not in ("wall_s", "setup_s", "preview_s")
        },
        "realtime_factor": sim_time / loop_s,
        "per_tick_us": {
            k: v for k, v in breakdown.items() if k not in ("wall_s", "setup_s", "preview_s")
        },
        # the floor of any control logic in Python (see _python_floor_seconds), against 2.5x
        "python_floor_vs_mj_step_ratio": floors["biped"]["vs_mj_step"],
        "humanoid_python_floor_vs_mj_step_ratio": floors["humanoid"]["vs_mj_step"],
        "python_floor_per_tick_us": floor_parts,
        "setup_s": breakdown["setup_s"],  # backend, settle and planning: outside the per-tick loop
        "preview_s": breakdown["preview_s"],  # of it, the momentum preview's prediction
        "long_walk": long_walk | {"steps": args.long_steps},
        # per simulated second, each over bare mj_step timed beside it (target within 10 %)
        "long_walk_cost_ratio": cost_long / cost_ten,
        # the same in wall seconds alone: it moves with the host's speed between the two
        "long_walk_wall_ratio": raw_ratio,
        "lipm_realtime_factor": sim_time / statistics.median(lipm),
        "threshold_wall_s": thr,
        "threshold_jobs2_over_jobs1": thr["jobs2"] / thr["jobs1"],
        # the lipm search's own time, without the process start (target < 1 s)
        "threshold_search_s": thr_search,
        # the first run after install (kernels compiled) over a cached one (target: <= 15 s more)
        "first_run": first_run,
        # one full-body search forked at the push over the same from t = 0 (target <= 0.85)
        "threshold_forked_over_cold": push["threshold_forked_over_cold"],
        # the same over the searches' own time, without the process start both commands pay
        "threshold_search_forked_over_cold": push["threshold_search_forked_over_cold"],
        "map_cells_per_s": push["map_cells_per_s"],  # the small full-body map, --jobs 2
        "map_ray_over_processes": push["map_ray_over_processes"],  # local Ray (target <= 1.2)
        # the same less Ray's fixed start and stop, measured apart (None without Ray)
        "map_ray_less_fixed_over_processes": push.get("map_ray_less_fixed_over_processes"),
        # the small map with runs stopped at recovery over the same with --full-runs
        "map_recovered_over_full_runs": push["map_recovered_over_full_runs"],
        "push_searches": push,
        "peak_rss_mb": long_walk["peak_rss_mb"],
    }
    text = json.dumps(results, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    sys.exit(main())

"""The closed loop live in MuJoCo's interactive viewer, paced to real time (``walker view``).

The viewer drives the same ``walker.runner.Walk`` that ``walker run`` drives, one control tick at
a time (``Walk.step``), as fast as the wall clock allows (or a quarter of it, in slow motion). It
never steps the physics itself: the window shows a copy of the robot's state (its own
``MjModel`` and ``MjData``), so nothing done in the window (a reset, a slider, a changed physics
option) reaches the walk except what this module sends on purpose, as pushes:

- a key push: a force at the whole-body COM for ``push_duration`` seconds, starting at the next
  tick, by default half of the LIPM bound for that direction at that time
  (``walker.push.bound.push_bound``, fixed footsteps), the directions turned with the plan's
  heading;
- a mouse perturbation (MuJoCo's own ctrl+right-drag, or anything that sets ``viewer.perturb``):
  at each tick while it is active, the spring force ``mujoco.mjv_applyPerturbForce`` computes for
  the selected body from the state at the tick's start, applied at that body's centre of mass
  for the tick (the moment of a grab point off the centre is not applied; ctrl+left-drag, a
  rotation, is not passed on).

Both are ``walker.scenario.Push`` entries added to the walk (``Walk.add_pushes``) starting at a
tick boundary, so they are quantised as scheduled pushes are and appear in the log and summary as
they do. The controller, estimator and planner never read pushes: the walk answers a live push
as it answers a scheduled one, without knowing it in advance. ``record`` writes the scenario with
the live pushes added, so ``walker run DIR/scenario.toml`` replays the walk bit for bit.

Markers (``user_scn``, drawn by ``walker.video``'s marker code): the planned footsteps (grey) and
the adjusted ones (purple), the desired ZMP (red disc), the measured ZMP (orange dot), the DCM
(blue disc), the whole-body COM with a plumb line to its ground projection (green), an arrow at
the COM along each push. A status line gives the time, the step, and whether the robot walks,
has fallen or has finished.
"""

from __future__ import annotations

import json
import math
import queue
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco  # before walker.video, which would otherwise choose an offscreen GL backend
import numpy as np
from numpy.typing import NDArray

from walker.atomic import atomic_write_bytes
from walker.errors import BackendUnavailableError, ScenarioError
from walker.runner import RunResult, Walk
from walker.scenario import Push, Scenario

__all__ = [
    "KEYS",
    "LiveViewer",
    "LiveWalk",
    "ViewOptions",
    "check_display",
    "recorded_scenario_toml",
    "write_recording",
]

# GLFW key codes (what the viewer's key callback receives) and what each does.
KEY_SPACE, KEY_BACKSPACE, KEY_MINUS, KEY_EQUAL = 32, 259, 45, 61
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP = 262, 263, 264, 265
# push directions about the plan's heading [deg]: forward, backward, left, right
PUSH_KEYS = {KEY_UP: ("forward", 0.0), KEY_DOWN: ("backward", 180.0),
             KEY_LEFT: ("left", 90.0), KEY_RIGHT: ("right", -90.0)}  # fmt: skip
KEYS = {
    "space": "pause / resume",
    "up, down, left, right": "push forward, backward, left, right (--push-force, --push-duration)",
    "backspace": "restart the walk",
    "-": "slow motion (x0.25)",
    "=": "real time (x1)",
    "ctrl + right-drag": "pull the body under the mouse (MuJoCo's perturbation)",
}
SLOW_MOTION = 0.25
FRAME_S = 1.0 / 60.0  # the loop's frame period [s]: one sync of the window per frame
MAX_LAG_S = 0.1  # a loop further behind the clock than this restarts its pacing from now [s]
MAX_FORCE_N = 1e5  # the push schema's bound on each component [N]
# the tracking camera at the start: from the side and in front, closer than the video's
CAMERA_DISTANCE_M, CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG = 2.8, 140.0, -38.0


def check_display() -> None:
    """Refuse (exit 2) where there is no display for the window to open on."""
    import os

    if not os.environ.get("DISPLAY"):
        raise BackendUnavailableError(
            "walker view opens a window and needs a display, but DISPLAY is not set; run it "
            "under X (or a virtual one: xvfb-run walker view ...), or render the walk headless "
            "instead: walker run SCENARIO --video FILE.mp4"
        )
    if not _x_display_opens():
        raise BackendUnavailableError(
            f"walker view cannot open the X display DISPLAY={os.environ['DISPLAY']!r} (no X "
            "server there, or no access to it); start one (Xvfb), fix DISPLAY, or render the "
            "walk headless: walker run SCENARIO --video FILE.mp4"
        )


def _x_display_opens() -> bool:
    """Whether Xlib can connect to $DISPLAY (GLFW would end the process if not); True where
    there is no Xlib to ask."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11")
    if name is None:
        return True
    x11 = ctypes.CDLL(name)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    display = x11.XOpenDisplay(None)
    if not display:
        return False
    x11.XCloseDisplay(display)
    return True


@dataclass(frozen=True)
class ViewOptions:
    """How the viewer pushes, paces and ends.

    Attributes:
        push_force: a key push's force [N]; None: half the LIPM bound in that direction then.
        push_duration: a key push's duration [s].
        speed: simulated seconds per wall second at the start (1 or ``SLOW_MOTION``).
        quit_at_end: close the window once the walk has ended (fallen or finished), for scripts.
    """

    push_force: float | None = None
    push_duration: float = 0.01
    speed: float = 1.0
    quit_at_end: bool = False


class LiveWalk:
    """A full-body walk and the pushes made live on it, added at tick boundaries."""

    def __init__(self, scenario: Scenario, seed: int | None = None) -> None:
        self.walk = Walk(scenario, "mujoco", seed)
        self.scenario = self.walk.scenario  # as it began: the scheduled pushes only
        self.live: list[Push] = []
        sim = self.scenario.simulation
        self._dt = sim.dt
        self._substeps = int(round(self.scenario.controller.control_dt / sim.dt))

    @property
    def robot(self):
        """The MujocoRobot the walk drives (its ``model`` and ``data``)."""
        return self.walk.simulator.robot

    @property
    def next_push_time(self) -> float:
        """When a push made now starts: the next tick's first physics step [s]."""
        return self.walk.tick * self._substeps * self._dt

    def push_now(self, force: NDArray | tuple, duration: float, point: str = "com") -> Push | None:
        """Push from the next tick on; None (nothing added) if the push would outlast the run or
        the walk is over."""
        start = self.next_push_time
        if self.walk.over or start + duration > self.scenario.total_time:
            return None
        f = np.clip(np.asarray(force, dtype=float), -MAX_FORCE_N, MAX_FORCE_N)
        push = Push(time=start, duration=float(duration), force=tuple(float(x) for x in f),
                    point=point)  # fmt: skip
        self.walk.add_pushes((push,))
        self.live.append(push)
        return push

    def key_push_force(self, direction_deg: float, force: float | None, duration: float) -> NDArray:
        """A key push's world force [N]: ``direction_deg`` about the plan's heading now, of
        ``force`` newtons, or half the LIPM bound in that direction at the push's start."""
        from walker.push.bound import push_bound

        snap = self.walk.snapshot()
        heading = float(snap["heading_reference"]) if snap else 0.0
        deg = direction_deg + math.degrees(heading)
        if force is None:
            bound = push_bound(self.scenario, deg, self.next_push_time, duration)
            force = 0.5 * bound.force_n
        u = math.radians(deg)
        return np.array([force * math.cos(u), force * math.sin(u), 0.0])

    def finish(self) -> RunResult:
        """The rest of the walk, headless, without further live pushes: the whole run's result."""
        return self.walk.finish()


# -- recording ---------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back to the same float (inf, nan too)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _toml_table(table: dict[str, Any], prefix: str, lines: list[str]) -> None:
    def is_table_array(v: Any) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    for key, v in table.items():
        if not isinstance(v, dict) and not is_table_array(v):
            lines.append(f"{_toml_key(key)} = {_toml_value(v)}")
    for key, v in table.items():
        name = f"{prefix}{_toml_key(key)}"
        if isinstance(v, dict):
            lines.extend(["", f"[{name}]"])
            _toml_table(v, name + ".", lines)
        elif is_table_array(v):
            for item in v:
                lines.extend(["", f"[[{name}]]"])
                _toml_table(item, name + ".", lines)


def recorded_scenario_toml(
    scenario_arg: str | Path,
    overrides: list[str],
    scenario: Scenario,
    live: list[Push],
) -> str:
    """The scenario as the viewer ran it (its file with the ``--set`` overrides, the robot model
    resolved, the seed written) with the live pushes added, as TOML text."""
    from walker.scenario import _raw_with_overrides

    _, raw, _ = _raw_with_overrides(scenario_arg, overrides)
    raw.setdefault("robot", {})["model"] = scenario.robot.model  # a name or an absolute path
    raw.setdefault("simulation", {})["seed"] = scenario.simulation.seed
    pushes = list(raw.get("pushes", []))
    for p in live:
        pushes.append({"time": p.time, "duration": p.duration, "force": list(p.force),
                       "point": p.point})  # fmt: skip
    raw["pushes"] = pushes
    if live:
        raw["description"] = (
            f"{raw.get('description', '')} (with {len(live)} live pushes from walker view)".strip()
        )
    lines = [
        "# Written by walker view: the scenario as it ran, with the pushes made live appended to",
        "# [[pushes]]. `walker run` on this file replays the walk bit for bit.",
    ]
    _toml_table(raw, "", lines)
    return "\n".join(lines) + "\n"


def write_recording(
    out: Path,
    result: RunResult,
    scenario_arg: str | Path,
    overrides: list[str],
    scenario: Scenario,
    live: list[Push],
) -> list[Path]:
    """Write ``out``/scenario.toml (checked to load back first), summary.json and log.npz."""
    import tomllib

    from walker.results import save_result
    from walker.scenario import scenario_from_dict

    out = Path(out)
    text = recorded_scenario_toml(scenario_arg, overrides, scenario, live)
    path = out / "scenario.toml"
    # what `walker run` will read: refuse to write a scenario it would not accept
    scenario_from_dict(tomllib.loads(text), str(path), "scenario", out)
    written = save_result(result, out)
    atomic_write_bytes(path, text.encode())
    return [path, *written]


# -- the window ----------------------------------------------------------------------------------
class LiveViewer:
    """``walker view``'s loop: the walk at the clock's pace, the window, the keys and the mouse.

    ``on_frame(viewer, live)``, when given, is called once per frame before the window is
    synced, with the passive viewer's handle and the ``LiveWalk`` (a test's hook: it can set
    ``viewer.perturb`` as the mouse does, under ``viewer.lock()``).
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        options: ViewOptions | None = None,
        on_frame=None,
    ) -> None:
        self.scenario = scenario
        self.seed = seed
        self.options = options or ViewOptions()
        self.on_frame = on_frame
        self.live = LiveWalk(scenario, seed)
        self.paused = False
        self.speed = self.options.speed
        self.message = ""  # the last action, shown under the status line
        self._keys: queue.SimpleQueue[int] = queue.SimpleQueue()
        robot = self.live.robot
        # the window's own copies: nothing done in it reaches the walk's model or data
        self.model = _copy_model(robot.model)
        self.data = mujoco.MjData(self.model)
        model_bodies = set(scenario.robot_model.body_names)
        self._push_bodies = {
            self.model.body(name).id: name for name in model_bodies if _has_body(self.model, name)
        }
        self._base = int(self.model.body(scenario.robot_model.base_body).id)
        self._foot = (float(scenario.robot.foot_length), float(scenario.robot.foot_width))
        # pacing: simulated and wall time walked, unpaused (the real-time ratio)
        self.sim_walked = 0.0
        self.wall_walked = 0.0
        self.frames = 0
        # what the pacing gave up when the machine fell behind the clock by more than MAX_LAG_S:
        # simulated seconds not walked (the walk goes on from where it is) and how many times
        self.sim_dropped = 0.0
        self.lags = 0

    # the key callback runs on the window's thread: it only queues
    def _on_key(self, key: int) -> None:
        self._keys.put(int(key))

    def _handle_keys(self) -> None:
        while True:
            try:
                key = self._keys.get_nowait()
            except queue.Empty:
                return
            if key == KEY_SPACE:
                self.paused = not self.paused
                self.message = "paused" if self.paused else "resumed"
            elif key == KEY_BACKSPACE:
                self.restart()
            elif key == KEY_MINUS:
                self.speed, self.message = SLOW_MOTION, f"slow motion x{SLOW_MOTION:g}"
            elif key == KEY_EQUAL:
                self.speed, self.message = 1.0, "real time x1"
            elif key in PUSH_KEYS:
                name, deg = PUSH_KEYS[key]
                o = self.options
                force = self.live.key_push_force(deg, o.push_force, o.push_duration)
                push = self.live.push_now(force, o.push_duration)
                if push is None:
                    self.message = f"no {name} push: the walk is over or would end during it"
                else:
                    self.message = (
                        f"push {name} at {push.time:.3f} s: {np.linalg.norm(force):.0f} N for "
                        f"{push.duration * 1000:g} ms"
                    )

    def restart(self) -> None:
        """A new walk of the scenario from t = 0 (its scheduled pushes, none of the live ones)."""
        self.live = LiveWalk(self.scenario, self.seed)
        self.message = "restarted"

    def _mouse_push(self, viewer) -> None:
        """The mouse's perturbation, if one is active on a body of the robot, as a push over the
        next tick (the spring force at the tick's start, at the body's centre of mass)."""
        pert = viewer.perturb
        with viewer.lock():
            select, active = int(pert.select), int(pert.active)
        if not active & mujoco.mjtPertBit.mjPERT_TRANSLATE or select not in self._push_bodies:
            return
        self._show_state()
        self.data.xfrc_applied[:] = 0.0
        with viewer.lock():
            mujoco.mjv_applyPerturbForce(self.model, self.data, pert)
        force = self.data.xfrc_applied[select, :3].copy()
        self.data.xfrc_applied[:] = 0.0
        if np.any(force != 0.0):
            self.live.push_now(force, self.scenario.controller.control_dt,
                               self._push_bodies[select])  # fmt: skip

    def _show_state(self) -> None:
        """Copy the walk's robot state into the window's data."""
        src = self.live.robot.data
        d = self.data
        d.qpos[:] = src.qpos
        d.qvel[:] = src.qvel
        d.time = self.live.walk.time
        mujoco.mj_forward(self.model, d)

    def status(self) -> str:
        walk = self.live.walk
        snap = walk.snapshot()
        steps = int(snap["steps_taken"]) if snap else 0
        status, reason = walk.status
        if status != "ok":
            state = f"{status.upper()}: {reason} (backspace restarts)"
        elif walk.over:
            state = "walk finished (backspace restarts)"
        else:
            state = "walking"
        extra = " PAUSED" if self.paused else ""
        return (
            f"t {walk.time:6.2f} s   step {steps}/{self.scenario.gait.steps}   {state}   "
            f"x{self.speed:g}{extra}"
        )

    def _draw(self, viewer) -> None:
        from walker.video import ADJUSTED_TOLERANCE_M, _draw_markers

        walk = self.live.walk
        snap = walk.snapshot()
        with viewer.lock():
            scn = viewer.user_scn
            scn.ngeom = 0
            if snap:
                t = walk.time
                rows = []
                for p in walk.scenario.pushes:
                    # a mouse push lasts one tick: drawn while it acts, a key push for longer
                    if p.point == "com" or p.time <= t < p.time + p.duration:
                        rows.append([p.time, p.duration, *p.force])
                log = {k: v[None] for k, v in snap.items() if v.shape == (2,)}
                for k in ("footsteps_planned", "footsteps_final", "footsteps_planned_yaw",
                          "footsteps_final_yaw"):  # fmt: skip
                    log[k] = snap[k]
                log["pushes"] = np.array(rows).reshape(-1, 5)
                moved = (
                    np.linalg.norm(snap["footsteps_final"] - snap["footsteps_planned"], axis=1)
                    > ADJUSTED_TOLERANCE_M
                )
                com3 = self.data.subtree_com[self._base].copy()
                _draw_markers(scn, mujoco, log, 0, t, com3, self._foot, moved)
        self._text.put(self.status() + ("\n" + self.message if self.message else ""))

    def _texts(self, viewer) -> None:
        """The status line's thread: ``set_texts`` waits for the window's next frame (tens of
        milliseconds on a software renderer), so the walk's loop only hands the text over."""
        shown = None
        while True:
            text = self._text.get()
            while not self._text.empty():  # the latest only
                text = self._text.get()
            if text is None:
                return
            if text != shown and viewer.is_running():
                viewer.set_texts(
                    (
                        mujoco.mjtFontScale.mjFONTSCALE_150,
                        mujoco.mjtGridPos.mjGRID_TOPLEFT,
                        text,
                        "",
                    )
                )
                shown = text

    def run(self) -> LiveWalk:
        """Open the window and walk until it is closed (or the walk ends, with ``quit_at_end``);
        returns the last walk (since the last restart)."""
        import mujoco.viewer

        self._show_state()
        before = set(threading.enumerate())
        try:
            viewer = mujoco.viewer.launch_passive(
                self.model, self.data, key_callback=self._on_key,
                show_left_ui=False, show_right_ui=False,
            )  # fmt: skip
        except mujoco.FatalError as exc:
            raise BackendUnavailableError(
                f"walker view cannot open a window on DISPLAY ({exc}); check the X server, or "
                "render the walk headless: walker run SCENARIO --video FILE.mp4"
            ) from None
        window_threads = set(threading.enumerate()) - before
        try:
            with viewer.lock():
                cam = viewer.cam
                cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                cam.trackbodyid = self._base
                cam.distance, cam.azimuth = CAMERA_DISTANCE_M, CAMERA_AZIMUTH_DEG
                cam.elevation = CAMERA_ELEVATION_DEG
                viewer.opt.flags[mujoco.mjtVisFlag.mjVIS_PERTFORCE] = True
                viewer.user_scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
                viewer.user_scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            self._text: queue.SimpleQueue[str | None] = queue.SimpleQueue()
            texts = threading.Thread(target=self._texts, args=(viewer,), daemon=True)
            texts.start()
            try:
                self._loop(viewer)
            finally:
                self._text.put(None)
                texts.join(timeout=1.0)
        finally:
            viewer.close()
            # Wait for the window's thread to end: a process leaving while it still draws
            # tears the X connection from under it (an X error, and a deadlock in GLFW's exit).
            for thread in window_threads:
                thread.join(timeout=5.0)
        return self.live

    def _loop(self, viewer) -> None:
        dt = self.scenario.controller.control_dt
        anchor_wall, anchor_sim, anchor_walk = time.perf_counter(), 0.0, self.live.walk
        anchor_sim = anchor_walk.time
        walked_from = None  # the last frame's start, if it walked: wall time counts frame to frame
        while viewer.is_running():
            frame = time.perf_counter()
            if walked_from is not None:
                self.wall_walked += frame - walked_from
            self._handle_keys()
            walk = self.live.walk
            if walk is not anchor_walk or self.paused or walk.over:
                anchor_wall, anchor_sim, anchor_walk = frame, walk.time, walk
            else:
                speed = self.speed
                target = anchor_sim + (frame - anchor_wall) * speed
                t_before = walk.time
                while not walk.over and walk.time + dt <= target + 1e-9:
                    self._mouse_push(viewer)
                    walk.step()
                    if time.perf_counter() - frame > 0.5 * FRAME_S:
                        break  # draw now; the pacing catches up next frame
                if target - walk.time > MAX_LAG_S * speed:  # the machine is too slow: go on
                    now = time.perf_counter()
                    self.sim_dropped += target + (now - frame) * speed - walk.time
                    self.lags += 1
                    anchor_wall, anchor_sim = now, walk.time  # from here
                self.sim_walked += walk.time - t_before
            self._show_state()
            if self.on_frame is not None:
                self.on_frame(viewer, self.live)
            self._draw(viewer)
            viewer.sync()
            self.frames += 1
            if self.options.quit_at_end and self.live.walk.over:
                break
            rest = frame + FRAME_S - time.perf_counter()
            if rest > 0:
                time.sleep(rest)
            walked_from = None if self.paused or self.live.walk.over else frame
        return

    @property
    def realtime_ratio(self) -> float | None:
        """Simulated over wall seconds while walking (not paused), at the current speed's 1."""
        return self.sim_walked / self.wall_walked if self.wall_walked > 0 else None

    @property
    def paced_ratio(self) -> float | None:
        """The simulated seconds walked and those the pacing dropped (``sim_dropped``) over the
        wall seconds walking: 1 when the pacing follows the clock, however slow the machine (a
        slow one drops, it does not fall further behind); ``realtime_ratio`` is this less what
        the machine could not keep up with."""
        walked = self.sim_walked + self.sim_dropped
        return walked / self.wall_walked if self.wall_walked > 0 else None


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.deepcopy(model)


def _has_body(model: mujoco.MjModel, name: str) -> bool:
    try:
        model.body(name)
    except KeyError:
        return False
    return True


def refuse_backend(backend: str) -> None:
    if backend != "mujoco":
        raise BackendUnavailableError(
            f"walker view shows the full body: --backend mujoco (got {backend!r}; the lipm "
            "backend has no body to draw)"
        )


def check_push_options(force: float | None, duration: float, dt: float) -> None:
    if force is not None and not (0.0 < force <= MAX_FORCE_N):
        raise ScenarioError("--push-force", "push_force", f"must be in (0, {MAX_FORCE_N:g}] N")
    if not (dt <= duration <= 10.0):
        raise ScenarioError(
            "--push-duration", "push_duration", f"must be in [simulation.dt = {dt:g}, 10] s"
        )

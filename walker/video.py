"""Offscreen MP4 video of a run, rendered after the fact from its log and the MuJoCo model.

The video never takes part in the simulation: ``render_video`` replays ``log["qpos"]`` (the MuJoCo
qpos at every control tick) through ``mj_forward`` and draws each frame with an offscreen
``mujoco.Renderer``, so a run is the same with or without a video by construction.

Timing: frame ``i`` shows simulated time ``i / fps`` (the last logged tick at or before it), so the
MP4 plays in real time. A log of ticks at times ``0 .. t_last`` gives ``floor(t_last * fps) + 1``
frames, which is ``sim_time * fps`` to within one frame (``sim_time = t_last + control_dt``).

Markers drawn into the scene (after ``update_scene``): the whole-body COM with a plumb line to its
ground projection (green), the desired ZMP (red disc), the measured ZMP (orange dot), the DCM (blue
disc), the planned footsteps (grey outlines, turned to their headings) and the adjusted ones
(purple), and an arrow at the COM along each push, held on screen for at least
``PUSH_ARROW_MIN_S`` so a 10 ms push is seen.

OpenGL: ``MUJOCO_GL`` selects MuJoCo's GL backend when ``mujoco`` is first imported. Importing this
module sets it to ``egl`` (headless, works on Mesa llvmpipe without a GPU) unless the user has set
it or mujoco is already imported. If EGL cannot make a context, the frames are rendered again in a
child process with ``MUJOCO_GL=osmesa`` (needs ``libosmesa6``), with a message saying so.

Speed (2-core CPU machine, Mesa llvmpipe, EGL, 640x480, render only): about 7 frames/s with
shadows, 15 with shadows off and 45 with shadows, reflections and multisampling (offsamples) off,
which is what ``render_video`` sets. With mj_forward, markers and libx264 (preset veryfast, CRF 23)
a 15 s walk at 30 fps (450 frames) renders and encodes at 45-58 frames/s end to end.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from walker.atomic import atomic_path
from walker.errors import BackendUnavailableError, ScenarioError, WalkerError

__all__ = ["render_video", "VideoInfo", "frame_ticks"]

_USER_MUJOCO_GL = os.environ.get("MUJOCO_GL")  # what the user asked for, before our default
if _USER_MUJOCO_GL is None and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "egl"


# Camera: a free camera that follows the COM from the side and slightly in front, and turns with
# the plan's heading (log["heading_reference"], when the log has it), so it keeps its view of the
# robot around a turn: the azimuth is this plus the heading.
CAMERA_DISTANCE_M = 3.4
CAMERA_AZIMUTH_DEG = 110.0  # 90 looks at the robot's left side; more is from in front
CAMERA_ELEVATION_DEG = -22.0
CAMERA_LOOKAT_HEIGHT_M = 0.55

PUSH_ARROW_MIN_S = 0.5  # a push shorter than this is still drawn for this long [s]
PUSH_ARROW_M_PER_N = 0.004  # arrow length per newton, clipped to the range below [m/N]
PUSH_ARROW_LENGTH_M = (0.15, 0.8)
# ZMP and DCM markers float just above the 3 cm sole, so a foot does not hide them [m].
MARKER_LIFT_M = 0.035
ADJUSTED_TOLERANCE_M = 1e-4  # landings moved less than this are not drawn as adjusted [m]

RGBA = {
    "com": (0.1, 0.85, 0.2, 1.0),
    "zmp_desired": (0.9, 0.1, 0.1, 0.9),
    "zmp_measured": (1.0, 0.55, 0.0, 1.0),
    "dcm": (0.15, 0.35, 1.0, 0.9),
    "planned": (0.8, 0.8, 0.8, 0.35),
    "adjusted": (0.65, 0.2, 0.9, 0.6),
    "push": (1.0, 0.5, 0.0, 1.0),
}


@dataclass(frozen=True)
class VideoInfo:
    """What was written and how fast."""

    path: str
    frames: int
    fps: float
    width: int
    height: int
    sim_time_s: float  # simulated time covered by the log [s]
    wall_time_s: float  # rendering and encoding [s]
    gl: str  # the MUJOCO_GL backend that rendered the frames

    @property
    def render_fps(self) -> float:
        return self.frames / self.wall_time_s if self.wall_time_s > 0 else math.inf


class _GLUnavailable(WalkerError):
    """No OpenGL context could be made with the current MUJOCO_GL."""


def frame_ticks(time_s: NDArray[np.float64], fps: float) -> NDArray[np.int64]:
    """Log row shown in each frame: frame i shows the last tick at or before time i / fps."""
    t_last = float(time_s[-1])
    n_frames = int(math.floor(t_last * fps + 1e-9)) + 1
    frame_times = np.arange(n_frames) / fps
    rows = np.searchsorted(time_s, frame_times + 1e-9, side="right") - 1
    return np.clip(rows, 0, len(time_s) - 1)


def _robot_of(scenario: Any) -> tuple[str, str | None, str | None, float]:
    """What the replay model is made from: the scenario's robot (its model and feet) and the
    physics step, as the run simulated it."""
    robot = scenario.robot
    return (robot.model, *robot.foot_bodies, float(scenario.simulation.dt))


def _replay_model(robot: tuple[str, str | None, str | None, float], width: int, height: int):
    """The robot's MuJoCo model as the run simulated it, with an offscreen buffer for the frames."""
    from walker.robot_model import load_robot_model
    from walker.sim.mujoco_model import compile_robot

    name, left, right, dt = robot
    model = compile_robot(load_robot_model(name, left, right), dt)
    buffer = model.vis.global_
    buffer.offwidth, buffer.offheight = max(buffer.offwidth, width), max(buffer.offheight, height)
    return model


def _check_size(width: int, height: int, fps: float, off: tuple[int, int]) -> None:
    for name, value, limit in (("width", width, off[0]), ("height", height, off[1])):
        if value <= 0 or value % 2:
            raise ScenarioError(f"--{name}", name, f"must be a positive even number, got {value}")
        if value > limit:
            raise ScenarioError(
                f"--{name}", name,
                f"{value} exceeds the model's offscreen buffer ({off[0]}x{off[1]}); raise "
                "<visual><global offwidth/offheight> in the scene",
            )  # fmt: skip
    if not fps > 0:
        raise ScenarioError("--fps", "fps", f"must be positive, got {fps}")


class _Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, total: int, enabled: bool | None = None) -> None:
        self.total = total
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()

    def update(self, done: int) -> None:
        if not self.enabled or (done % 10 and done != self.total):
            return
        width = 30
        filled = int(width * done / max(self.total, 1))
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        sys.stderr.write(
            f"\rrendering [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} frames "
            f"({rate:.0f} fps)"
        )
        if done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _add_geom(scn, mujoco, geom_type, size, pos, rgba, mat=None) -> Any:
    if scn.ngeom >= scn.maxgeom:
        return None
    g = scn.geoms[scn.ngeom]
    mat = np.eye(3).ravel() if mat is None else np.asarray(mat, dtype=float).ravel()
    mujoco.mjv_initGeom(
        g, geom_type, np.asarray(size, float), np.asarray(pos, float), mat, np.asarray(rgba, float)
    )
    scn.ngeom += 1
    return g


def _add_connector(scn, mujoco, geom_type, width, start, end, rgba) -> None:
    g = _add_geom(scn, mujoco, geom_type, np.zeros(3), np.zeros(3), rgba)
    if g is not None:
        mujoco.mjv_connector(g, geom_type, width, np.asarray(start, float), np.asarray(end, float))


def _yaw_matrix(yaw: float) -> NDArray[np.float64]:
    """The rotation by ``yaw`` [rad] about z, row-major (3, 3), for a marker's ``mat``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _draw_markers(scn, mujoco, log, row, t, com3, foot, moved) -> None:
    """Overlay markers for log row ``row`` (time ``t``); ``com3`` is the whole-body COM [m]."""
    G = mujoco.mjtGeom
    z = MARKER_LIFT_M
    length, width = foot
    planned_yaw = log.get("footsteps_planned_yaw", np.zeros(len(log["footsteps_planned"])))
    final_yaw = log.get("footsteps_final_yaw", planned_yaw)
    for i, (x, y) in enumerate(log["footsteps_planned"]):
        _add_geom(scn, mujoco, G.mjGEOM_BOX, (0.5 * length, 0.5 * width, 0.001), (x, y, 0.001),
                  RGBA["planned"], _yaw_matrix(planned_yaw[i]))  # fmt: skip
        if moved[i]:
            fx, fy = log["footsteps_final"][i]
            _add_geom(scn, mujoco, G.mjGEOM_BOX, (0.5 * length, 0.5 * width, 0.0015),
                      (fx, fy, 0.0015), RGBA["adjusted"], _yaw_matrix(final_yaw[i]))  # fmt: skip
    com_xy = log["com_true"][row] if "com_true" in log else com3[:2]
    ground = np.array([com_xy[0], com_xy[1], 0.002])
    _add_geom(scn, mujoco, G.mjGEOM_SPHERE, (0.03, 0, 0), com3, RGBA["com"])
    _add_connector(scn, mujoco, G.mjGEOM_CAPSULE, 0.004, com3, ground, RGBA["com"])
    _add_geom(scn, mujoco, G.mjGEOM_CYLINDER, (0.025, 0.002, 0), ground, RGBA["com"])
    if "zmp_desired" in log:
        x, y = log["zmp_desired"][row]
        _add_geom(scn, mujoco, G.mjGEOM_CYLINDER, (0.04, 0.002, 0), (x, y, z + 0.001),
                  RGBA["zmp_desired"])  # fmt: skip
    if "zmp_measured" in log:
        x, y = log["zmp_measured"][row]
        _add_geom(
            scn, mujoco, G.mjGEOM_SPHERE, (0.02, 0, 0), (x, y, z + 0.01), RGBA["zmp_measured"]
        )
    if "dcm_true" in log:
        x, y = log["dcm_true"][row]
        _add_geom(scn, mujoco, G.mjGEOM_CYLINDER, (0.03, 0.004, 0), (x, y, z + 0.002), RGBA["dcm"])
    for t0, dur, *force in np.asarray(log.get("pushes", np.zeros((0, 5)))).reshape(-1, 5):
        f = np.asarray(force, float)
        norm = float(np.linalg.norm(f))
        if norm == 0.0 or not (t0 <= t < t0 + max(dur, PUSH_ARROW_MIN_S)):
            continue
        arrow = float(np.clip(norm * PUSH_ARROW_M_PER_N, *PUSH_ARROW_LENGTH_M))
        _add_connector(scn, mujoco, G.mjGEOM_ARROW, 0.02, com3 - f / norm * arrow, com3,
                       RGBA["push"])  # fmt: skip


def _render_here(
    log: Mapping[str, NDArray],
    path: Path,
    fps: float,
    width: int,
    height: int,
    foot: tuple[float, float],
    robot: tuple[str, str | None, str | None, float],
    progress: bool | None,
    camera: tuple[float, float] = (CAMERA_DISTANCE_M, CAMERA_ELEVATION_DEG),
) -> VideoInfo:
    import imageio.v2 as imageio
    import mujoco

    _check_size(width, height, fps, (10**9, 10**9))
    model = _replay_model(robot, width, height)
    qpos = np.asarray(log["qpos"], dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq or qpos.shape[0] != len(log["time"]):
        raise WalkerError(
            f"log['qpos'] has shape {qpos.shape}; expected ({len(log['time'])}, {model.nq}) for "
            f"the robot {robot[0]}"
        )
    model.vis.quality.offsamples = 0  # multisampling roughly halves the software frame rate
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # noqa: BLE001 - any GL failure means: try another backend
        raise _GLUnavailable(f"{type(exc).__name__}: {exc}") from exc
    rows = frame_ticks(np.asarray(log["time"]), fps)
    free = next(j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
    body = int(model.jnt_bodyid[free])  # the floating base: its subtree is the robot
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = camera[0], CAMERA_AZIMUTH_DEG, camera[1]
    opt = mujoco.MjvOption()
    moved = np.zeros(len(log.get("footsteps_planned", ())), dtype=bool)
    if "footsteps_final" in log and len(moved):
        diff = np.asarray(log["footsteps_final"]) - np.asarray(log["footsteps_planned"])
        moved = np.linalg.norm(diff, axis=1) > ADJUSTED_TOLERANCE_M
    log = {"footsteps_planned": np.zeros((0, 2)), **log}
    heading = np.asarray(log["heading_reference"]) if "heading_reference" in log else None
    bar = _Progress(len(rows), progress)
    t0 = time.perf_counter()
    try:
        with atomic_path(path, suffix=".tmp.mp4") as tmp:
            writer = imageio.get_writer(
                tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
                quality=None, macro_block_size=2, ffmpeg_log_level="error",
                ffmpeg_params=["-preset", "veryfast", "-crf", "23"],
            )  # fmt: skip
            try:
                scn = renderer.scene
                for i, row in enumerate(rows):
                    data.qpos[:] = qpos[row]
                    mujoco.mj_forward(model, data)
                    com3 = data.subtree_com[body].copy()
                    cam.lookat[:] = (com3[0], com3[1], CAMERA_LOOKAT_HEIGHT_M)
                    if heading is not None:  # turn with the robot
                        cam.azimuth = CAMERA_AZIMUTH_DEG + math.degrees(heading[row])
                    renderer.update_scene(data, cam, opt)
                    scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
                    scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
                    _draw_markers(scn, mujoco, log, row, i / fps, com3, foot, moved)
                    writer.append_data(renderer.render())
                    bar.update(i + 1)
            finally:
                writer.close()
    finally:
        renderer.close()
    wall = time.perf_counter() - t0
    dt = float(log["time"][1] - log["time"][0]) if len(log["time"]) > 1 else 0.0
    return VideoInfo(str(path), len(rows), float(fps), width, height,
                     float(log["time"][-1]) + dt, wall, os.environ.get("MUJOCO_GL", ""))  # fmt: skip


def _render_in_child(log, path, fps, width, height, foot, robot, progress, camera, gl) -> VideoInfo:
    """Render in a fresh Python process with ``MUJOCO_GL=gl`` (the GL backend is fixed at import)."""
    with tempfile.TemporaryDirectory(prefix="walker-video-") as tmp:
        log_path = Path(tmp) / "log.npz"
        np.savez(log_path, **{k: np.asarray(v) for k, v in log.items()})
        job = {"log": str(log_path), "path": str(path), "fps": fps, "width": width,
               "height": height, "foot": list(foot), "robot": list(robot),
               "progress": progress, "camera": list(camera),
               "info": str(Path(tmp) / "info.json")}  # fmt: skip
        job_path = Path(tmp) / "job.json"
        job_path.write_text(json.dumps(job))
        env = {**os.environ, "MUJOCO_GL": gl, "PYOPENGL_PLATFORM": gl}
        r = subprocess.run(
            [sys.executable, "-m", "walker.video", "--render-job", str(job_path)],
            env=env, stdout=subprocess.PIPE, stderr=None if progress else subprocess.PIPE,
            text=True,
        )  # fmt: skip
        if r.returncode != 0:
            last = (r.stderr or "").strip().splitlines()[-1:]
            raise _GLUnavailable(last[0] if last else f"child exited {r.returncode}")
        return VideoInfo(**json.loads(Path(job["info"]).read_text()))


def render_video(
    log: Mapping[str, NDArray],
    scenario: Any,
    path: str | Path,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    *,
    progress: bool | None = None,
    camera_distance_m: float = CAMERA_DISTANCE_M,
    camera_elevation_deg: float = CAMERA_ELEVATION_DEG,
) -> VideoInfo:
    """Render ``log["qpos"]`` to an H.264 MP4 at ``path`` that plays in real time.

    Args:
        log: a run's log; needs ``time`` (n,) and ``qpos`` (n, nq); uses, when present, the COM,
            ZMP and DCM traces, ``footsteps_planned``/``footsteps_final`` and ``pushes``.
        scenario: the run's Scenario (gives the robot and its foot size).
        path: output file (written to a temporary name beside it, then renamed).
        fps: frames per second of video and of simulated time [1/s].
        width, height: frame size in pixels (even, within the scene's offscreen buffer).
        progress: progress bar on stderr; default only when stderr is a terminal.
        camera_distance_m: the following camera's distance from the COM [m].
        camera_elevation_deg: its elevation (negative looks down) [deg].

    Returns:
        What was written: frame count, size, simulated and wall time, the GL backend used.

    Raises:
        WalkerError: ``qpos`` is missing or does not fit the model; no GL backend works.
        ScenarioError: bad size or fps.
    """
    if "qpos" not in log:
        raise BackendUnavailableError(
            "the log has no 'qpos' (joint positions); a video needs a run of the full-body "
            "backend (--backend mujoco)"
        )
    path = Path(path)
    foot = (float(scenario.robot.foot_length), float(scenario.robot.foot_width))
    camera = (float(camera_distance_m), float(camera_elevation_deg))
    robot = _robot_of(scenario)
    args = (log, path, float(fps), int(width), int(height), foot, robot, progress, camera)
    try:
        return _render_here(*args)
    except _GLUnavailable as exc:
        current = os.environ.get("MUJOCO_GL", "")
        if _USER_MUJOCO_GL is not None:
            raise WalkerError(
                f"cannot render with MUJOCO_GL={current!r} ({exc}); try MUJOCO_GL=egl "
                "(needs libegl1) or MUJOCO_GL=osmesa (needs libosmesa6)"
            ) from exc
        first_error = exc
    for gl in ("egl", "osmesa"):
        if gl == current:
            continue
        print(
            f"walker video: OpenGL with MUJOCO_GL={current!r} failed ({first_error}); "
            f"retrying with MUJOCO_GL={gl} in a child process",
            file=sys.stderr,
        )
        try:
            return _render_in_child(*args, gl)
        except _GLUnavailable as exc:
            current, first_error = gl, exc
    raise WalkerError(
        f"no OpenGL backend could render offscreen (last: {first_error}); install libegl1 and "
        "libegl-mesa0 (EGL) or libosmesa6 (OSMesa)"
    )


def _child_main(argv: list[str]) -> int:
    """``python -m walker.video --render-job JOB.json``: the GL-fallback child process."""
    p = argparse.ArgumentParser(prog="walker.video")
    p.add_argument("--render-job", type=Path, required=True)
    job = json.loads(p.parse_args(argv).render_job.read_text())
    with np.load(job["log"]) as z:
        log = {k: z[k] for k in z.files}
    info = _render_here(
        log, Path(job["path"]), job["fps"], job["width"], job["height"], tuple(job["foot"]),
        tuple(job["robot"]), job["progress"], tuple(job["camera"]),
    )  # fmt: skip
    Path(job["info"]).write_text(json.dumps(asdict(info)))
    return 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))

"""``walker video``: run a scenario on the full body and render it (``walker.video``) to an MP4.

The command line only: the rendering is ``walker.video.render_video``, which a notebook can call
without argparse.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from walker.errors import BackendUnavailableError, ScenarioError

__all__ = ["VIDEO_FILE", "add_arguments", "run_command"]

VIDEO_FILE = "video.mp4"  # in --out DIR when no FILE is given


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker video``: ``[SCENARIO] [FILE.mp4] [--out DIR]``."""
    from walker.cli import (
        add_backend_argument,
        add_scenario_argument,
        add_seed_argument,
        add_set_argument,
    )

    p.description = (
        "Run a scenario on the full-body backend and render it offscreen to an H.264 MP4: FILE "
        f"if given, else DIR/{VIDEO_FILE}. Exit 0 if the robot walked, 1 if it fell (the video "
        "of the fall is still written), 2 on bad input."
    )
    add_scenario_argument(p)
    p.add_argument(
        "file", nargs="?", type=Path, default=None, metavar="FILE.mp4",
        help=f"output video; a lone argument ending in .mp4 is this file (default: "
        f"DIR/{VIDEO_FILE})",
    )  # fmt: skip
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help=f"output directory for {VIDEO_FILE} when FILE is not given (default: runs/SCENARIO)",
    )  # fmt: skip
    add_backend_argument(
        p, help="mujoco: the full body in MuJoCo; lipm is refused (it logs no joint positions)"
    )
    p.add_argument(
        "--fps", type=float, default=30.0, help="frames per simulated second (default: 30)"
    )
    p.add_argument("--width", type=int, default=640, help="frame width [px], even (default: 640)")
    p.add_argument("--height", type=int, default=480, help="frame height [px], even (default: 480)")
    add_seed_argument(p)
    add_set_argument(p)


def run_command(args: argparse.Namespace) -> int:
    """``walker video``: run the scenario, then render its log; 0 if the robot walked, 1 if it
    fell (the video is written either way). Bad input raises before the run."""
    from walker.cli import _check_writable_dir, check_seed
    from walker.scenario import load_scenario
    from walker.video import _check_size, render_video

    name, file = args.scenario, args.file
    if file is None and name.endswith(".mp4"):  # ``walker video walk.mp4``: the default scenario
        name, file = "ten_steps", Path(name)
    scenario = load_scenario(name, args.overrides)
    _check_size(args.width, args.height, args.fps, (10**9, 10**9))
    check_seed(args.seed)
    if args.backend != "mujoco":
        raise BackendUnavailableError(
            f"backend {args.backend!r} logs no joint positions (qpos); a video needs "
            "--backend mujoco"
        )
    from walker.guards import check_full_body

    check_full_body(scenario.robot_model)
    if file is None:
        out = args.out if args.out is not None else Path("runs") / scenario.name
        _check_writable_dir(out, "--out")
        file = out / VIDEO_FILE
    else:
        if file.is_dir():
            raise ScenarioError("FILE.mp4", str(file), "is a directory, expected a file name")
        _check_writable_dir(file.parent, "FILE.mp4")
    from walker.runner import run

    result = run(scenario, backend=args.backend, seed=args.seed)
    info = render_video(result.log, scenario, file, args.fps, args.width, args.height)
    print(
        f"{scenario.name} on {args.backend}: {result.status}; wrote {info.path} "
        f"({info.frames} frames, {info.width}x{info.height} at {info.fps:g} fps, "
        f"{info.sim_time_s:.2f} s simulated; rendered in {info.wall_time_s:.1f} s, "
        f"{info.render_fps:.0f} frames/s, MUJOCO_GL={info.gl})"
    )
    return 0 if result.status == "ok" else 1

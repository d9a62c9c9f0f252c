"""``walker view``: the closed loop live in MuJoCo's viewer (``walker.viewer``).

Only ``argparse`` at import: ``walker --help`` lists the command without loading MuJoCo.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "run_command"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    from walker.cli import (
        add_backend_argument,
        add_scenario_argument,
        add_seed_argument,
        add_set_argument,
    )

    add_scenario_argument(p)
    add_backend_argument(p, help="mujoco: the full body, the only backend the viewer draws")
    add_seed_argument(p)
    add_set_argument(p)
    p.add_argument(
        "--record", "--out", dest="out", type=Path, default=None, metavar="DIR",
        help="on closing, write DIR/scenario.toml (the scenario with the live pushes, for "
        "walker run), DIR/summary.json and DIR/log.npz (default: write nothing)",
    )  # fmt: skip
    p.add_argument(
        "--push-force", type=float, default=None, metavar="N",
        help="a key push's force [N] (default: half the LIPM bound in its direction then)",
    )  # fmt: skip
    p.add_argument("--push-duration", type=float, default=0.01, metavar="S",
                   help="a key push's duration [s] (default: 0.01)")  # fmt: skip
    p.add_argument("--slow", action="store_true",
                   help="start in slow motion, x0.25 (default: real time)")  # fmt: skip
    p.add_argument("--quit-at-end", action="store_true",
                   help="close the window once the walk has ended, for scripts (default: "
                   "wait for a restart or for the window to close)")  # fmt: skip


def run_command(args: argparse.Namespace) -> int:
    """Open the viewer; on closing, write the recording if asked. Exit 0 if the last walk did
    not fall, 1 if it fell or diverged."""
    from walker.cli import _check_writable_dir, check_seed
    from walker.errors import WalkerError
    from walker.scenario import load_scenario
    from walker.viewer import check_display, check_push_options, refuse_backend

    check_display()  # before anything slow
    refuse_backend(args.backend)
    check_seed(args.seed)
    scenario = load_scenario(args.scenario, args.overrides)
    check_push_options(args.push_force, args.push_duration, scenario.simulation.dt)
    if args.out is not None:
        _check_writable_dir(args.out, "--record")
    from walker.guards import check_full_body

    check_full_body(scenario.robot_model)
    from walker.viewer import SLOW_MOTION, LiveViewer, ViewOptions, write_recording

    options = ViewOptions(
        push_force=args.push_force,
        push_duration=args.push_duration,
        speed=SLOW_MOTION if args.slow else 1.0,
        quit_at_end=args.quit_at_end,
    )
    viewer = LiveViewer(scenario, args.seed, options)
    live = viewer.run()
    ratio = viewer.realtime_ratio
    pace = f"; paced at {ratio:.3f} of the clock" if ratio is not None else ""
    walked = live.walk.time
    result = live.finish() if args.out is not None else None
    status, reason = live.walk.status
    print(
        f"{scenario.name}: viewed {walked:.2f} s, {len(live.live)} live pushes{pace}; "
        + ("walking" if status == "ok" else f"{status.upper()}: {reason}")
    )
    if result is not None:
        try:
            written = write_recording(
                args.out, result, args.scenario, args.overrides, live.walk.scenario, live.live
            )
        except OSError as exc:
            raise WalkerError(
                f"{args.out}: cannot write the recording: {exc.strerror or exc}"
            ) from None
        print(f"  {result.status} over the whole run; wrote " + ", ".join(map(str, written)))
        return 0 if result.status == "ok" else 1
    return 0 if status == "ok" else 1

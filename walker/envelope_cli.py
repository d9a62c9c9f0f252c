"""``walker envelope``: run the gait envelope's maps and random gaits, write JSON and PNG.

The concept (the envelope, the gaits, the runs, the figure) lives in ``walker.envelope``; this
module parses the arguments and prints.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from walker.cli import add_backend_argument, add_jobs_argument, add_scenario_argument
from walker.envelope import (
    MAX_DCM_RMS_M,
    MAX_LANDING_ERROR_M,
    RANGE_FIELDS,
    envelope_of,
    format_counts,
    format_result,
    measure_envelope,
    narrow_envelope,
    plot_envelope,
    write_envelope_json,
)
from walker.errors import ScenarioError, WalkerError
from walker.progress import advance, progress_bar, write_line

__all__ = ["add_arguments", "run_command", "JSON_FILE", "PLOT_FILE"]

JSON_FILE, PLOT_FILE = "envelope.json", "envelope.png"
DEFAULT_GRID, DEFAULT_SAMPLES = 6, 20
MAX_SEED = 2**63 - 1  # as simulation.seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker envelope``."""
    p.description = (
        "Walk/fall map over the gait envelope of a scenario's robot: SD x DSD/SD and SL x SW grids "
        "plus random gaits, each run on the scenario with gait overrides; writes "
        "DIR/envelope.json and DIR/envelope.png. "
        f"A gait meets the criteria when it does not fall, its DCM RMS is at most "
        f"{MAX_DCM_RMS_M * 1000:g} mm per plane and every landing is within "
        f"{MAX_LANDING_ERROR_M * 1000:g} mm of its plan. Exit 0 when every run ran (whether "
        "it walked or fell), 1 when one crashed."
    )
    add_scenario_argument(
        p, "the base scenario, whose robot's envelope is mapped (default: ten_steps)"
    )
    add_backend_argument(p)
    add_jobs_argument(p)
    p.add_argument(
        "--grid", type=int, default=DEFAULT_GRID, metavar="N",
        help=f"points per axis of each map, 0 for no maps (default: {DEFAULT_GRID})",
    )  # fmt: skip
    p.add_argument(
        "--samples", type=int, default=DEFAULT_SAMPLES, metavar="N",
        help=f"random gaits drawn from the envelope (default: {DEFAULT_SAMPLES})",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0, metavar="S",
        help="seed of the random gaits' draw, not the scenario's simulation.seed (default: 0)",
    )  # fmt: skip
    p.add_argument(
        "--within", action="append", default=[], metavar="FIELD=LO:HI",
        help="draw the random gaits from this part of the envelope only, e.g. "
        "step_duration=0.5:0.8 (repeatable; fields: " + ", ".join(RANGE_FIELDS) + "; "
        "default: the whole envelope)",
    )  # fmt: skip
    p.add_argument(
        "--out", type=Path, default=Path("runs") / "envelope", metavar="DIR",
        help=f"output directory, for DIR/{JSON_FILE} and DIR/{PLOT_FILE} "
        "(default: runs/envelope)",
    )  # fmt: skip


def _gait_label(kind: str, index: int) -> str:
    return f"{kind} {index}"


def _command(args: argparse.Namespace) -> str:
    return shlex.join(
        [
            "walker", "envelope", args.scenario, "--backend", args.backend, "--jobs", str(args.jobs),
            "--grid", str(args.grid), "--samples", str(args.samples), "--seed", str(args.seed),
            *(f"--within={r}" for r in args.within), "--out", str(args.out),
        ]
    )  # fmt: skip


def run_command(args: argparse.Namespace) -> int:
    """``walker envelope``: one line per gait, a summary line; 0 if every run ran, 1 if one crashed."""
    from walker.cli import _check_writable_dir

    if args.jobs < 1:
        raise ScenarioError("--jobs", "jobs", f"must be a positive integer, got {args.jobs}")
    if args.grid < 0 or args.grid == 1:
        raise ScenarioError("--grid", "grid", f"must be 0 (no maps) or at least 2, got {args.grid}")
    if args.samples < 0:
        raise ScenarioError(
            "--samples", "samples", f"must be a non-negative integer, got {args.samples}"
        )
    if not 0 <= args.seed <= MAX_SEED:
        raise ScenarioError(
            "--seed", "seed", f"must be an integer in [0, {MAX_SEED}], got {args.seed}"
        )
    from walker.scenario import load_scenario

    narrow_envelope(args.within, envelope_of(load_scenario(args.scenario)))  # refused here
    _check_writable_dir(args.out, "--out")

    with progress_bar("envelope", unit="gait") as bar:
        gaits: list[tuple[str, int]] = []  # every gait's (kind, index), in run order
        finished: list[tuple[str, int]] = []

        def started(kinds: list[tuple[str, int]]) -> None:
            gaits.extend(kinds)
            advance(bar, 0, _gait_label(*gaits[0]), total=len(gaits))

        def show(kind: str, index: int, result) -> None:
            write_line(format_result(kind, index, result))
            finished.append((kind, index))
            done = len(finished)
            advance(bar, done, _gait_label(*gaits[done]) if done < len(gaits) else "")

        data = measure_envelope(
            grid=args.grid,
            samples=args.samples,
            seed=args.seed,
            backend=args.backend,
            jobs=args.jobs,
            progress=show,
            command=_command(args),
            started=started,
            within=args.within,
            base=args.scenario,
        )
    json_path, png_path = args.out / JSON_FILE, args.out / PLOT_FILE
    try:
        write_envelope_json(data, json_path)
        plot_envelope(data, png_path)
    except OSError as exc:
        raise WalkerError(f"{args.out}: cannot write the results: {exc.strerror or exc}") from None
    print(format_counts(data["counts"]))
    print(f"  wrote {json_path}, {png_path}")
    if data["counts"]["crashed"]:
        print(f"walker: error: {data['counts']['crashed']} run(s) crashed", file=sys.stderr)
        return 1
    return 0

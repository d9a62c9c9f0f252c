"""``walker threshold``: find the largest push a scenario survives, print it, write it as JSON.

The concept (the bound, the search, where its simulations run) lives in ``walker.push``; this
module parses the arguments and prints.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from walker.atomic import atomic_write_json
from walker.cli import (
    add_backend_argument,
    add_deprecated_alias,
    add_jobs_argument,
    add_scenario_argument,
    add_seed_argument,
    add_set_argument,
    check_seed,
)
from walker.errors import ScenarioError
from walker.progress import advance, progress_bar
from walker.push.search import (
    DEFAULT_START_FORCE_N,
    Progress,
    SearchProgress,
    ThresholdResult,
    find_threshold,
    parse_direction,
)
from walker.versions import provenance

__all__ = [
    "JSON_FILE",
    "add_arguments",
    "add_push_arguments",
    "default_out",
    "format_threshold",
    "run_command",
]

JSON_FILE = "threshold.json"


def _show_search(bar: tqdm) -> Progress:
    """Draw a search's rounds on ``bar``: the bracket so far, and a total once it is bracketed."""

    def show(p: SearchProgress) -> None:
        if p.survived_n is not None and p.fell_n is not None:
            span = f"[{p.survived_n:g}, {p.fell_n:g}] N"
        else:
            span = "bracketing"
        total = p.rounds + p.rounds_left if p.rounds_left is not None else None
        advance(bar, p.rounds, f"{span}, {p.sims} sims", total)

    return show


def format_threshold(r: ThresholdResult) -> str:
    """Human lines about a threshold."""
    if not r.feedback:
        mode = "feed-forward only"
    elif r.step_adjustment:
        mode = "LQG + step adjustment" + (" + timing" if r.step_timing else "")
    else:
        mode = "LQG, fixed footsteps"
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


def add_push_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments ``walker threshold`` and ``walker map`` share."""
    add_scenario_argument(p)
    p.add_argument(
        "--duration", type=float, default=0.01, metavar="S", help="push length [s] (default: 0.01)"
    )
    add_backend_argument(p)
    add_seed_argument(p)
    add_jobs_argument(p)
    add_set_argument(p, "step_adjustment.enabled=true")
    p.add_argument(
        "--no-fork", dest="fork", action="store_false",
        help="run every simulation from t = 0 instead of forking one walk at the push "
        "(the same answer, slower; for benchmarks and checks; default: fork)",
    )  # fmt: skip
    p.add_argument(
        "--full-runs", dest="recover", action="store_false",
        help="simulate every survived push to the end of the walk instead of stopping it once "
        "it has recovered (back on its plan for a step; slower; for checks; default: stop)",
    )  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker threshold``."""
    p.description = (
        "Find the largest horizontal push a scenario survives (doubling, then bisection), "
        "compare it with the LIPM bound and write DIR/threshold.json. Exit 0 when the bracket "
        "holds (survives the force, falls at one resolution more), 1 when there is no "
        "threshold (the robot falls unpushed, or survives the largest push)."
    )
    add_push_arguments(p)
    p.add_argument(
        "--angle", default="forward", metavar="ANGLE",
        help="push direction: forward, backward, left, right or -360 to 360 deg from +x, "
        "anticlockwise; --direction is its old spelling (default: forward)",
    )  # fmt: skip
    add_deprecated_alias(p, "--direction", "--angle", dest="angle")
    p.add_argument(
        "--time", type=float, default=2.5, metavar="S", help="push start [s] (default: 2.5)"
    )
    p.add_argument(
        "--resolution", type=float, default=1.0, metavar="N",
        help="force resolution [N] (default: 1)",
    )  # fmt: skip
    p.add_argument(
        "--start", type=float, default=DEFAULT_START_FORCE_N, metavar="N",
        help=f"first force tried [N] (default: {DEFAULT_START_FORCE_N:g})",
    )  # fmt: skip
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help=f"output directory, for DIR/{JSON_FILE}; the old --json FILE writes FILE instead "
        "(default: runs/SCENARIO_threshold)",
    )  # fmt: skip
    add_deprecated_alias(
        p, "--json", f"--out DIR (it writes DIR/{JSON_FILE})", dest="json", type=Path,
        metavar="FILE", default=None,
    )  # fmt: skip


def default_out(scenario: str, command: str) -> Path:
    """``runs/SCENARIO_COMMAND``, SCENARIO a bundled name or a .toml file's stem."""
    return Path("runs") / f"{Path(scenario).stem}_{command}"


def run_command(args: argparse.Namespace) -> int:
    """``walker threshold``: print the threshold and write it as JSON.

    The JSON goes to ``--json FILE`` when that (old) spelling is given, else (and also when
    ``--out`` is given too) to ``DIR/threshold.json``. 0 when the bracket holds, 1 when there
    is no threshold; bad input raises ScenarioError before any simulation or file.
    """
    from walker.cli import _check_writable_dir
    from walker.scenario import load_scenario

    direction = parse_direction(args.angle, args.angle_option)
    check_seed(args.seed)
    scenario = load_scenario(args.scenario, args.overrides)
    if args.seed is not None:  # as walker run --seed
        scenario = scenario.with_seed(args.seed)
    targets = []
    if args.json is not None:
        if args.json.is_dir():
            raise ScenarioError(
                "--json", "json", f"{args.json} is a directory, expected a file name"
            )
        _check_writable_dir(args.json.parent, "--json")
        targets.append(args.json)
    if args.out is not None or args.json is None:
        out = args.out if args.out is not None else default_out(args.scenario, "threshold")
        _check_writable_dir(out, "--out")
        targets.append(out / JSON_FILE)
    with progress_bar("threshold", unit="round") as bar:
        result = find_threshold(
            scenario,
            direction,
            time=args.time,
            duration=args.duration,
            backend=args.backend,
            resolution=args.resolution,
            jobs=args.jobs,
            start_force=args.start,
            progress=_show_search(bar),
            overrides=tuple(args.overrides),
            fork=args.fork,
            recover=args.recover,
        )
    print(format_threshold(result))
    record = {**result.to_dict(), "seed": scenario.simulation.seed, "generated_at": provenance()}
    for path in targets:
        atomic_write_json(path, record)
    print("  wrote " + ", ".join(str(t) for t in targets))
    return 0 if result.survived_at_max and result.fell_at_max_plus_resolution else 1

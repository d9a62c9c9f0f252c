"""``walker map``: push thresholds over direction and phase for four ablations, table and plot.

The concept (the cells, the resumable ``map.json``, the polar plot) lives in ``walker.push.map``;
this module parses the arguments and prints.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

from walker.errors import ScenarioError
from walker.progress import advance, progress_bar
from walker.push.map import (
    ABLATIONS,
    MAP_FILE,
    PLOT_FILE,
    MapProgress,
    compute_map,
    plot_map,
)
from walker.threshold_cli import add_push_arguments

__all__ = ["add_arguments", "format_map", "run_command"]


def _cell_text(cell: dict | None) -> str:
    if cell is None:
        return f"{'-':>13s}"
    if cell["max_force_n"] is None:
        return f"{'falls unpushed':>13s}"
    return f"{cell['max_force_n']:13g}"


def _show_map(bar: tqdm) -> Callable[[MapProgress], None]:
    """Draw a map's cells on ``bar``: done of total (resumed ones included), the current cell."""

    def show(p: MapProgress) -> None:
        if bar.total is None:  # the first report: a resumed map starts where it stopped
            bar.total = p.total
            bar.initial = bar.n = bar.last_print_n = p.done
        advance(bar, p.done, p.current or "")

    return show


def format_map(data: dict) -> str:
    """One table per push time: direction x ablation [N], and the fixed-footstep bound."""
    lines = []
    names = list(ABLATIONS)
    for t in sorted({c["push_time_s"] for c in data["cells"]}):
        lines.append(f"push at t = {t:.3f} s   [N]")
        lines.append("  dir [deg]  " + "  ".join(f"{n:>13s}" for n in names) + "      bound")
        for d in sorted({c["direction_deg"] for c in data["cells"]}):
            by = {
                c["ablation"]: c
                for c in data["cells"]
                if c["push_time_s"] == t and c["direction_deg"] == d
            }
            vals = "  ".join(_cell_text(by.get(n)) for n in names)
            bound = next(iter(by.values()))["bound_force_n"] if by else float("nan")
            lines.append(f"  {d:9g}  {vals}  {bound:9.0f}")
    return "\n".join(lines)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker map``."""
    p.description = (
        "Push thresholds over direction and push phase for feed-forward only, LQG, LQG + step "
        "adjustment and LQG + step adjustment + timing; writes DIR/map.json (resumable) and "
        "DIR/map.png."
    )
    add_push_arguments(p)
    p.add_argument("--directions", type=int, default=16, help="push directions (default 16)")
    p.add_argument("--phases", type=int, default=4, help="push times within the step (default 4)")
    p.add_argument("--step", type=int, default=2, help="the step the pushes land in (default 2)")
    p.add_argument("--resolution", type=float, default=5.0, help="force resolution [N] (default 5)")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default runs/SCENARIO_map)"
    )


def _command(args: argparse.Namespace, out: Path) -> list[str]:
    cmd = ["walker", "map", args.scenario]
    for o in args.overrides:
        cmd += ["--set", o]
    cmd += ["--directions", str(args.directions), "--phases", str(args.phases)]
    cmd += ["--step", str(args.step), "--duration", f"{args.duration:g}"]
    cmd += ["--resolution", f"{args.resolution:g}", "--backend", args.backend]
    cmd += [] if args.fork else ["--no-fork"]
    return [*cmd, "--jobs", str(args.jobs), "--out", str(out)]


def run_command(args: argparse.Namespace) -> int:
    """``walker map``: compute the missing cells, write map.json and map.png."""
    import shlex

    name = args.scenario
    out = args.out if args.out is not None else Path("runs") / f"{Path(name).stem}_map"
    if out.exists() and not out.is_dir():
        raise ScenarioError("--out", "out", f"{out} exists and is not a directory")
    with progress_bar("map", unit="cell") as bar:
        data = compute_map(
            name,
            out,
            overrides=tuple(args.overrides),
            directions=args.directions,
            phases=args.phases,
            step=args.step,
            duration=args.duration,
            backend=args.backend,
            resolution=args.resolution,
            jobs=args.jobs,
            command=shlex.join(_command(args, out)),
            progress=_show_map(bar),
            fork=args.fork,
        )
    plot_map(data, out / PLOT_FILE)
    print(format_map(data))
    print(f"  wrote {out / MAP_FILE}, {out / PLOT_FILE}")
    return 0

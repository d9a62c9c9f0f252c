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
    check_ablations,
    compute_map,
    plot_map,
)
from walker.threshold_cli import add_push_arguments, default_out

__all__ = ["add_arguments", "format_map", "run_command"]


def _cell_text(cell: dict | None) -> str:
    if cell is None:
        return f"{'-':>13s}"
    if "failure" in cell:
        return f"{'failed':>13s}"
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
    """One table per push time: direction x ablation [N], and the fixed-footstep bound; then
    the cells that failed, with why."""
    lines = []
    names = list(data.get("settings", {}).get("ablations", ABLATIONS))
    failed = data.get("failed", [])
    everything = [*data["cells"], *failed]
    for t in sorted({c["push_time_s"] for c in everything}):
        lines.append(f"push at t = {t:.3f} s   [N]")
        lines.append("  dir [deg]  " + "  ".join(f"{n:>13s}" for n in names) + "      bound")
        for d in sorted({c["direction_deg"] for c in everything}):
            by = {
                c["ablation"]: c
                for c in everything
                if c["push_time_s"] == t and c["direction_deg"] == d
            }
            vals = "  ".join(_cell_text(by.get(n)) for n in names)
            bounds = [c["bound_force_n"] for c in by.values() if "bound_force_n" in c]
            bound = bounds[0] if bounds else float("nan")
            lines.append(f"  {d:9g}  {vals}  {bound:9.0f}")
    for f in failed:
        lines.append(
            f"  failed after {f['attempts']} attempts: {_cell_label_of(f)}: {f['failure']}"
        )
    return "\n".join(lines)


def _cell_label_of(cell: dict) -> str:
    return f"{cell['ablation']} {cell['direction_deg']:g} deg t = {cell['push_time_s']:g} s"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``walker map``."""
    p.description = (
        "Push thresholds over direction and push phase for feed-forward only, LQG, LQG + step "
        "adjustment and LQG + step adjustment + timing; writes DIR/map.json (resumable: a "
        "rerun computes only the missing cells) and DIR/map.png. Exit 0 when every cell has a "
        "threshold, 1 when some failed."
    )
    add_push_arguments(p)
    p.add_argument(
        "--directions", type=int, default=16, metavar="N",
        help="push directions, evenly spaced from 0 deg (default: 16)",
    )  # fmt: skip
    p.add_argument(
        "--phases", type=int, default=4, metavar="N",
        help="push times within the step (default: 4)",
    )  # fmt: skip
    p.add_argument(
        "--step", type=int, default=2, metavar="K", help="the step the pushes land in (default: 2)"
    )
    p.add_argument(
        "--resolution", type=float, default=5.0, metavar="N",
        help="force resolution [N] (default: 5)",
    )  # fmt: skip
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help=f"output directory, for DIR/{MAP_FILE} and DIR/{PLOT_FILE} "
        "(default: runs/SCENARIO_map)",
    )  # fmt: skip
    p.add_argument(
        "--no-warm", dest="warm", action="store_false",
        help="start every cell's search from the first force of a cold search, not from a "
        "finished neighbour's threshold (the same map where survival is monotone in the force; "
        "default: warm starts)",
    )  # fmt: skip
    p.add_argument(
        "--warm-step", type=float, default=0.0, metavar="FRACTION",
        help="a warm search's first step away from its guess, as a fraction of the guess "
        "(default 0: one resolution; 0.1 takes about a fifth fewer simulations on the default "
        "full-body map, and where survival is not monotone can find another transition)",
    )  # fmt: skip
    p.add_argument(
        "--ablations", default=",".join(ABLATIONS), metavar="A,B",
        help=f"comma-separated, from {', '.join(ABLATIONS)} (default: all of them)",
    )  # fmt: skip
    p.add_argument(
        "--executor", default="processes", metavar="processes|ray",
        help="where cells run: processes (--jobs worker processes) or ray "
        "(pip install 'walker[cluster]'): a local Ray of --jobs CPUs, or the cluster at --address "
        "(default: processes)",
    )  # fmt: skip
    p.add_argument(
        "--address", default=None, metavar="ADDR",
        help="with --executor ray: join the Ray cluster there, e.g. HOST:6379 or auto "
        "(default: a local Ray)",
    )  # fmt: skip


def _command(args: argparse.Namespace, out: Path) -> list[str]:
    cmd = ["walker", "map", args.scenario]
    for o in args.overrides:
        cmd += ["--set", o]
    cmd += [] if args.seed is None else ["--seed", str(args.seed)]
    cmd += ["--directions", str(args.directions), "--phases", str(args.phases)]
    cmd += ["--step", str(args.step), "--duration", f"{args.duration:g}"]
    cmd += ["--resolution", f"{args.resolution:g}", "--backend", args.backend]
    cmd += [] if args.fork else ["--no-fork"]
    cmd += [] if args.recover else ["--full-runs"]
    cmd += [] if args.warm else ["--no-warm"]
    cmd += ["--warm-step", f"{args.warm_step:g}"] if args.warm_step else []
    ablations = _ablations(args)
    if ablations != tuple(ABLATIONS):
        cmd += ["--ablations", ",".join(ablations)]
    if args.executor != "processes":
        cmd += ["--executor", args.executor]
    if args.address is not None:
        cmd += ["--address", args.address]
    return [*cmd, "--jobs", str(args.jobs), "--out", str(out)]


def _ablations(args: argparse.Namespace) -> tuple[str, ...]:
    return check_ablations(tuple(a.strip() for a in args.ablations.split(",") if a.strip()))


def _overrides(args: argparse.Namespace) -> tuple[str, ...]:
    """The user's ``--set`` strings, then ``--seed`` as the override every cell's scenario is
    loaded with: the same scenario as ``walker run --seed`` runs (``Scenario.with_seed``)."""
    seed = () if args.seed is None else (f"simulation.seed={args.seed}",)
    return (*args.overrides, *seed)


def run_command(args: argparse.Namespace) -> int:
    """``walker map``: compute the missing cells, write map.json and map.png; 0 when every cell
    has a threshold, 1 when some failed (they are listed, and a rerun tries them again)."""
    import shlex

    from walker.cli import check_seed

    name = args.scenario
    ablations = _ablations(args)  # bad input before anything runs
    check_seed(args.seed)
    out = args.out if args.out is not None else default_out(name, "map")
    if out.exists() and not out.is_dir():
        raise ScenarioError("--out", "out", f"{out} exists and is not a directory")
    with progress_bar("map", unit="cell") as bar:
        data = compute_map(
            name,
            out,
            overrides=_overrides(args),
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
            recover=args.recover,
            warm=args.warm,
            warm_step=args.warm_step,
            executor=args.executor,
            address=args.address,
            ablations=ablations,
        )
    plot_map(data, out / PLOT_FILE)
    print(format_map(data))
    print(f"  wrote {out / MAP_FILE}, {out / PLOT_FILE}")
    return 1 if data.get("failed") else 0

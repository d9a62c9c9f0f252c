"""The ``walker`` command line: run, list, model."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from walker.errors import BackendUnavailableError, ScenarioError, WalkerError

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

# Subcommands that live in their own module: each module has ``add_arguments(parser)`` and
# ``run_command(args) -> int``, and raises ScenarioError for bad input.
_PLUGINS: dict[str, tuple[str, str]] = {
    "threshold": ("walker.threshold", "largest push survived, vs the LIPM bound"),
    "map": ("walker.push_map", "push thresholds over direction and phase for three ablations"),
    "figures": ("walker.figures", "regenerate every figure of the paper (PNG + README index)"),
    "video": ("walker.video", "run a scenario and render it to an H.264 MP4 (offscreen)"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 too; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"walker: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="walker", description="DCM/LQG biped walking (Kasaei et al., IROS 2019).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario and write summary.json and log.npz")
    r.add_argument("scenario", nargs="?", default="ten_steps", help="bundled name or .toml path")
    r.add_argument(
        "--backend", default="mujoco", help="mujoco (full body, default) or lipm (reduced model)"
    )
    r.add_argument(
        "--out", type=Path, default=None, help="output directory (default runs/SCENARIO)"
    )
    r.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    r.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario field by dotted path with a TOML value, e.g. gait.steps=4",
    )  # fmt: skip
    r.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    r.add_argument("--video", type=Path, default=None, metavar="FILE.mp4",
                   help="also render an H.264 video of the run (full body only)")  # fmt: skip
    sub.add_parser("list", help="list the bundled scenarios")
    sub.add_parser("model", help="print the biped model's kinematic check")
    for name, (module, help_text) in _PLUGINS.items():
        mod = importlib.import_module(module)
        mod.add_arguments(sub.add_parser(name, help=help_text))
    return p


def _cmd_run(args: argparse.Namespace) -> int:
    from walker.results import format_summary, save_result
    from walker.runner import BACKENDS, run
    from walker.scenario import load_scenario

    scenario = load_scenario(args.scenario, args.overrides)
    if args.backend not in BACKENDS:
        raise BackendUnavailableError(
            f"unknown backend {args.backend!r}; choose one of {', '.join(BACKENDS)}"
        )
    if args.seed is not None and args.seed < 0:
        raise ScenarioError("--seed", "seed", f"must be a non-negative integer, got {args.seed}")
    if args.video is not None and args.backend != "mujoco":
        raise BackendUnavailableError("--video needs the full-body backend (--backend mujoco)")
    result = run(scenario, backend=args.backend, seed=args.seed)
    out = args.out if args.out is not None else Path("runs") / scenario.name
    written = save_result(result, out)
    if not args.no_plots:
        from walker.plots import write_run_plots

        written += write_run_plots(
            result, out, scenario.robot.foot_length, scenario.robot.foot_width
        )
    if args.video is not None:
        from walker.video import render_video

        render_video(result.log, result.summary, args.video)
        written.append(args.video)
    print(format_summary(result.summary))
    print("  wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK if result.status == "ok" else EXIT_FAILED


def _cmd_list() -> int:
    from walker.scenario import bundled_scenarios, load_scenario

    for name in bundled_scenarios():
        print(f"{name:24s} {load_scenario(name).description}")
    return EXIT_OK


def _cmd_model() -> int:
    from walker.model_check import format_model_report, model_report

    print(format_model_report(model_report()))
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``walker`` console script; returns the exit status."""
    args = _build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "list":
            return _cmd_list()
        if args.command == "model":
            return _cmd_model()
        return importlib.import_module(_PLUGINS[args.command][0]).run_command(args)
    except (ScenarioError, BackendUnavailableError) as exc:
        print(f"walker: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WalkerError as exc:
        print(f"walker: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("walker: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `walker list | head`: the reader left, nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

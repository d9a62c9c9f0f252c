"""The ``walker`` command line: run, list, model."""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from walker.errors import BackendUnavailableError, ModelError, ScenarioError, WalkerError

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
MAX_SEED = 2**63 - 1  # as simulation.seed
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130, 143

# Subcommands that live in their own module: each module has ``add_arguments(parser)`` and
# ``run_command(args) -> int``, and raises ScenarioError for bad input.
_PLUGINS: dict[str, tuple[str, str]] = {
    "threshold": ("walker.threshold_cli", "largest push survived, vs the LIPM bound"),
    "map": ("walker.map_cli", "push thresholds over direction and phase for four ablations"),
    "figures": ("walker.figures", "regenerate every figure of the paper (PNG + README index)"),
    "video": ("walker.video", "run a scenario and render it to an H.264 MP4 (offscreen)"),
    "envelope": ("walker.envelope_cli", "walk/fall map over the gait envelope (SD x DSD, SL x SW)"),
    "view": ("walker.view_cli", "the closed loop live in MuJoCo's viewer, paced to real time"),
}


class _Terminated(KeyboardInterrupt):
    """SIGTERM, delivered as an interrupt so that the same clean-up runs as for Ctrl-C."""


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises _Terminated in this process (the main thread only)."""
    try:
        previous = signal.getsignal(signal.SIGTERM)
        owner = os.getpid()

        def handler(signum: int, frame: object) -> None:
            if os.getpid() != owner:  # a forked worker inherited this: die as SIGTERM would
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                os.kill(os.getpid(), signal.SIGTERM)
                return
            raise _Terminated

        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. main() called from a worker thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 too; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"walker: error: {message}\n")


class _Version(argparse.Action):
    """``--version``: walker's, MuJoCo's, Pinocchio's and NumPy's versions, the CPU and the BLAS
    kernels, then exit 0."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from walker.versions import format_machine, format_versions, machine, versions

        print(format_versions(versions()))
        print(format_machine(machine()))
        parser.exit(EXIT_OK)


def _command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if any."""
    return next((a for a in argv if not a.startswith("-")), None)


def _build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; given the subcommand about to run, only its plugin module is imported."""
    p = _Parser(prog="walker", description="DCM/LQG biped walking (Kasaei et al., IROS 2019).")
    p.add_argument(
        "--version",
        action=_Version,
        help="print the versions of walker, mujoco, pin and numpy, the CPU and the BLAS kernels",
    )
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
    r.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also write a Rerun recording of the run (needs walker[rerun])")  # fmt: skip
    sub.add_parser("list", help="list the bundled scenarios and the robot each walks")
    m = sub.add_parser(
        "model", help="what walker read from a scenario's robot model, and MuJoCo vs Pinocchio"
    )
    m.add_argument("scenario", nargs="?", default="ten_steps", help="bundled name or .toml path")
    m.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario field, e.g. robot.model=path/to/robot.xml (default: none)",
    )  # fmt: skip
    m.add_argument("--json", action="store_true", help="print the report as JSON")
    # A plugin's module (and what it imports: the controller, matplotlib, Ray's glue) is loaded
    # only for its own command; the others get their one-line help, which is all that
    # ``walker --help`` shows of them.
    for name, (module, help_text) in _PLUGINS.items():
        parser = sub.add_parser(name, help=help_text)
        if command == name:
            importlib.import_module(module).add_arguments(parser)
    return p


def _check_writable_dir(path: Path, option: str) -> None:
    """Fail before the run, not after it, if ``path`` cannot become a directory we write into."""
    probe = Path(path)
    if probe.exists() and not probe.is_dir():
        raise ScenarioError(option, str(path), "exists and is not a directory")
    while not probe.exists():  # the nearest existing ancestor is where mkdir will start
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ScenarioError(
            option, str(path), f"cannot be created: {probe} is not a writable directory"
        )


def _cmd_run(args: argparse.Namespace) -> int:
    from walker.scenario import load_scenario

    scenario = load_scenario(args.scenario, args.overrides)  # before the runner's imports
    from walker.results import format_summary, save_result
    from walker.runner import BACKENDS, run

    if args.backend not in BACKENDS:
        raise BackendUnavailableError(
            f"unknown backend {args.backend!r}; choose one of {', '.join(BACKENDS)}"
        )
    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise ScenarioError(
            "--seed", "seed", f"must be an integer in [0, {MAX_SEED}], got {args.seed}"
        )
    if args.video is not None and args.backend != "mujoco":
        raise BackendUnavailableError("--video needs the full-body backend (--backend mujoco)")
    if args.backend == "mujoco":
        from walker.guards import check_full_body

        check_full_body(scenario.robot_model)
    out = args.out if args.out is not None else Path("runs") / scenario.name
    _check_writable_dir(out, "--out")
    if args.video is not None:
        _check_writable_dir(args.video.parent, "--video")
    if args.rerun is not None:
        from walker.rerun_log import check_rerun, run_recorded

        check_rerun()
        _check_writable_dir(args.rerun.parent, "--rerun")
        result = run_recorded(scenario, args.backend, args.seed, args.rerun)
    else:
        result = run(scenario, backend=args.backend, seed=args.seed)
    try:
        written = save_result(result, out)
        if not args.no_plots:
            from walker.plots import write_run_plots

            written += write_run_plots(
                result, out, scenario.robot.foot_length, scenario.robot.foot_width
            )
    except OSError as exc:  # e.g. the disk filled up during the run: one line, not a traceback
        raise WalkerError(f"{out}: cannot write the results: {exc.strerror or exc}") from None
    if args.video is not None:
        from walker.video import render_video

        render_video(result.log, scenario, args.video)
        written.append(args.video)
    if args.rerun is not None:
        written.append(args.rerun)
    print(format_summary(result.summary))
    print("  wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK if result.status == "ok" else EXIT_FAILED


def _cmd_list() -> int:
    from walker.scenario import bundled_scenarios, load_scenario

    rows = [(name, load_scenario(name)) for name in bundled_scenarios()]
    width = max(len(name) for name, _ in rows)
    robots = max(len(scenario.robot.model) for _, scenario in rows)
    for name, scenario in rows:
        print(f"{name:{width}s}  {scenario.robot.model:{robots}s}  {scenario.description}")
    return EXIT_OK


def _cmd_model(args: argparse.Namespace) -> int:
    import json

    from walker.scenario import load_robot

    robot = load_robot(args.scenario, args.overrides)
    from walker.guards import check_full_body
    from walker.model_check import format_model_report, model_report

    check_full_body(robot)
    report = model_report(robot)
    print(json.dumps(report, indent=2) if args.json else format_model_report(report))
    return EXIT_OK


def _forget_unhandled_interrupt() -> None:
    """Keep CPython from ending this process by SIGINT once it has exited with our status.

    CPython remembers a KeyboardInterrupt that ended any code run through its ``PyRun_*`` API
    (a process-wide flag, set although Python code up the stack catches the interrupt), and
    when a ``python -m`` run has exited it kills itself with SIGINT if the flag is set: the
    status a parent sees is then -2, not ``EXIT_INTERRUPTED``. Extension modules' inits run
    code that way: measured here, 17 of 30 runs of ``python -m walker.cli run`` sent SIGINT
    0.30-0.58 s in, while scipy's extension modules were being imported, printed the one line
    and ended with -2 (the ``walker`` script, whose SystemExit ends the interpreter directly,
    30 of 30 with 130). Each ``PyRun_*`` call clears the flag first, so an empty one forgets
    the caught interrupt.
    """
    import ctypes

    try:
        ctypes.pythonapi.PyRun_SimpleStringFlags(b"", None)
    except AttributeError:  # not CPython (no such function): nothing to forget
        pass


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _cmd_run(args)
    if args.command == "list":
        return _cmd_list()
    if args.command == "model":
        return _cmd_model(args)
    return importlib.import_module(_PLUGINS[args.command][0]).run_command(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``walker`` console script; returns the exit status."""
    try:
        with _sigterm_as_interrupt():
            argv = sys.argv[1:] if argv is None else argv
            args = _build_parser(_command_of(argv)).parse_args(argv)
            return _dispatch(args)
    except (ScenarioError, BackendUnavailableError, ModelError) as exc:
        print(f"walker: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WalkerError as exc:
        print(f"walker: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except _Terminated:
        print("walker: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("walker: interrupted", file=sys.stderr)
        _forget_unhandled_interrupt()
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `walker list | head`: the reader left, nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

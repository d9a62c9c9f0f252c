"""The ``walker`` command line: run, list, model, and the plugin commands of ``_PLUGINS``.

One grammar for every command: a scenario is the first positional argument (default
``ten_steps``), ``--out DIR`` is the directory a command writes into, ``--backend`` takes one of
``BACKENDS``, ``--seed`` overrides the scenario's seed, ``--jobs`` defaults to the machine's cores,
``--set KEY=VALUE`` overrides a scenario field, and every ``--help`` line gives its default. Bad
input exits 2 before anything is written; an old spelling of a changed option still works and
says on stderr what replaces it.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from walker.errors import BackendUnavailableError, ModelError, ScenarioError, WalkerError

__all__ = [
    "BACKENDS",
    "add_backend_argument",
    "add_deprecated_alias",
    "add_jobs_argument",
    "add_scenario_argument",
    "add_seed_argument",
    "add_set_argument",
    "check_seed",
    "default_jobs",
    "deprecated",
    "main",
]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
MAX_SEED = 2**63 - 1  # as simulation.seed
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130, 143
# walker.runner.BACKENDS, named here so that parsing imports no simulation code (a test keeps the
# two equal)
BACKENDS = ("lipm", "mujoco")

# Subcommands that live in their own module: each module has ``add_arguments(parser)`` and
# ``run_command(args) -> int``, and raises ScenarioError for bad input.
_PLUGINS: dict[str, tuple[str, str]] = {
    "threshold": (
        "walker.threshold_cli",
        "find the largest push a scenario survives, vs the LIPM bound; write threshold.json",
    ),
    "map": (
        "walker.map_cli",
        "push thresholds over direction and phase for four ablations; write map.json, map.png",
    ),
    "figures": ("walker.figures", "regenerate every figure of the paper (PNG + README index)"),
    "video": (
        "walker.video_cli",
        "run a scenario on the full body and render it to an H.264 MP4 (offscreen)",
    ),
    "envelope": (
        "walker.envelope_cli",
        "walk/fall map over the gait envelope (SD x DSD, SL x SW); write envelope.json, .png",
    ),
    "view": (
        "walker.view_cli",
        "walk a scenario live in MuJoCo's viewer, paced to real time; push it by key or mouse",
    ),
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
    """argparse with walker's error line and exit status; a subcommand's parser (``intermixed``)
    takes its positional arguments before, between or after the options."""

    intermixed = False

    def error(self, message: str) -> None:  # argparse exits 2 too; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"walker: error: {message}\n")

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        # parse_known_intermixed_args calls parse_known_args twice (options, then positionals):
        # those calls are the plain parse
        if not self.intermixed or getattr(self, "_in_intermixed", False):
            return super().parse_known_args(args, namespace)
        self._in_intermixed = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._in_intermixed = False


class _HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: ...)" to an option's help that does not say its default itself."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" in text
            or action.default in (None, argparse.SUPPRESS, False, True, [])
            or not (action.option_strings or action.nargs in ("?", "*"))
        ):
            return text
        return text + " (default: %(default)s)"


def deprecated(message: str) -> None:
    """Tell the user about an old spelling: a DeprecationWarning for Python callers and, since
    Python hides those outside ``__main__``, the same line on stderr."""
    warnings.warn(message, DeprecationWarning, stacklevel=3)
    print(f"walker: {message}", file=sys.stderr)


class _Deprecated(argparse.Action):
    """An option's old spelling: stores its value as ``instead`` does, and says to use that."""

    def __init__(self, option_strings: list[str], dest: str, instead: str, **kwargs) -> None:
        self.instead = instead
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        deprecated(f"{option_string} is deprecated, use {self.instead}")
        setattr(namespace, self.dest, values)
        setattr(namespace, f"{self.dest}_option", option_string)  # which spelling to name


def add_deprecated_alias(
    p: argparse.ArgumentParser, old: str, instead: str, dest: str, **kwargs
) -> None:
    """``old`` works as ``instead`` (hidden from --help) and warns; ``args.<dest>_option`` names
    the spelling used, for error messages (``instead`` when the old one was not given)."""
    kwargs.setdefault("default", argparse.SUPPRESS)  # the new spelling's default stands
    p.add_argument(old, dest=dest, action=_Deprecated, instead=instead, help=argparse.SUPPRESS,
                   **kwargs)  # fmt: skip
    p.set_defaults(**{f"{dest}_option": instead.split()[0]})


def _backend(text: str) -> str:
    if text not in BACKENDS:
        raise argparse.ArgumentTypeError(
            f"unknown backend {text!r}; choose one of {', '.join(BACKENDS)}"
        )
    return text


def add_backend_argument(
    p: argparse.ArgumentParser,
    default: str = "mujoco",
    help: str = "mujoco: the full body in MuJoCo; lipm: the reduced model (fast)",
) -> None:
    """``--backend {lipm,mujoco}``: a name outside ``BACKENDS`` exits 2, listing them."""
    p.add_argument("--backend", type=_backend, choices=BACKENDS, default=default,
                   help=f"{help} (default: {default})")  # fmt: skip


def default_jobs() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def add_jobs_argument(p: argparse.ArgumentParser, what: str = "simulations") -> None:
    """``--jobs N``, default the machine's cores; results do not depend on it."""
    p.add_argument(
        "--jobs", type=_positive_int, default=default_jobs(), metavar="N",
        help=f"{what} in parallel; the results do not depend on it "
        f"(default: the machine's cores, {default_jobs()} here)",
    )  # fmt: skip


def add_seed_argument(p: argparse.ArgumentParser) -> None:
    """``--seed S``: the scenario's simulation.seed (measurement noise), as ``walker run``'s."""
    p.add_argument(
        "--seed", type=int, default=None, metavar="S",
        help="random seed of the measurement noise, 0 to 2**63 - 1 (default: the scenario's "
        "simulation.seed)",
    )  # fmt: skip


def check_seed(seed: int | None) -> None:
    """Refuse a seed outside simulation.seed's range (bad input, before anything runs)."""
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise ScenarioError("--seed", "seed", f"must be an integer in [0, {MAX_SEED}], got {seed}")


def add_scenario_argument(p: argparse.ArgumentParser, help: str | None = None) -> None:
    p.add_argument(
        "scenario", nargs="?", default="ten_steps", metavar="SCENARIO",
        help=help or "bundled name (walker list) or .toml path (default: ten_steps)",
    )  # fmt: skip


def add_set_argument(p: argparse.ArgumentParser, example: str = "gait.steps=4") -> None:
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help=f"override a scenario field by dotted path with a TOML value, e.g. {example}; "
        "repeatable (default: none)",
    )  # fmt: skip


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
    p = _Parser(
        prog="walker",
        description="DCM/LQG biped walking (Kasaei et al., IROS 2019) on MuJoCo robots.",
        epilog="walker COMMAND --help describes a command's options and their defaults. "
        "Exit status: 0 success, 1 the robot fell or a run failed, 2 bad input.",
        formatter_class=_HelpFormatter,
    )
    p.add_argument(
        "--version",
        action=_Version,
        help="print the versions of walker, mujoco, pin and numpy, the CPU and the BLAS kernels",
    )
    sub = p.add_subparsers(title="commands", dest="command", required=True, metavar="COMMAND")

    def command_parser(name: str, help_text: str, description: str | None = None):
        parser = sub.add_parser(
            name, help=help_text, description=description or help_text[:1].upper() + help_text[1:]
            + ".", formatter_class=_HelpFormatter,
        )  # fmt: skip
        parser.intermixed = True
        return parser

    r = command_parser(
        "run",
        "run a scenario and write summary.json, log.npz and the plots",
        "Run a scenario and write DIR/summary.json, DIR/log.npz and the PNG plots. Exit 0 if "
        "the robot walked, 1 if it fell.",
    )
    add_scenario_argument(r)
    add_backend_argument(r)
    r.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help="output directory (default: runs/SCENARIO)",
    )  # fmt: skip
    add_seed_argument(r)
    add_set_argument(r)
    r.add_argument("--no-plots", action="store_true",
                   help="do not write the PNG plots (default: write them)")  # fmt: skip
    r.add_argument("--video", type=Path, default=None, metavar="FILE.mp4",
                   help="also render an H.264 video of the run, full body only (default: no "
                   "video; walker video does the same alone)")  # fmt: skip
    r.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also write a Rerun recording of the run (needs walker[rerun]; default: "
                   "none)")  # fmt: skip
    ls = command_parser(
        "list",
        "list the bundled scenarios and the robot each walks",
        "List the bundled scenarios: name, robot and description, one a line.",
    )
    ls.add_argument(
        "--json", action="store_true",
        help="print the scenarios and the bundled robots as JSON (default: a table)",
    )  # fmt: skip
    m = command_parser(
        "model",
        "what walker read from a scenario's robot model, and MuJoCo vs Pinocchio",
        "Report what walker read from a scenario's robot model (joints, feet, mass, drive) and "
        "check MuJoCo's kinematics against Pinocchio's. Exit 2 if the model is refused.",
    )
    add_scenario_argument(m)
    add_set_argument(m, "robot.model=path/to/robot.xml")
    m.add_argument("--json", action="store_true",
                   help="print the report as JSON (default: text)")  # fmt: skip
    # A plugin's module (and what it imports: the controller, matplotlib, Ray's glue) is loaded
    # only for its own command; the others get their one-line help, which is all that
    # ``walker --help`` shows of them.
    for name, (module, help_text) in _PLUGINS.items():
        parser = command_parser(name, help_text)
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
    check_seed(args.seed)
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


def _cmd_list(args: argparse.Namespace) -> int:
    from walker.scenario import bundled_scenarios, load_scenario

    rows = [(name, load_scenario(name)) for name in bundled_scenarios()]
    if args.json:
        import json

        from walker.robot_model import bundled_robots

        scenarios = [
            {"name": name, "robot": s.robot.model, "description": s.description} for name, s in rows
        ]
        robots = [
            {"name": robot, "scene": str(path),
             "scenarios": [name for name, s in rows if s.robot.model == robot]}
            for robot, path in bundled_robots().items()
        ]  # fmt: skip
        print(json.dumps({"scenarios": scenarios, "robots": robots}, indent=2))
        return EXIT_OK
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
    code that way, so a ``python -m walker.cli run`` interrupted while scipy's extension
    modules are imported (about half a second in) prints the one line and ends with -2; the
    ``walker`` script, whose SystemExit ends the interpreter directly, ends with 130 either way.
    Each ``PyRun_*`` call clears the flag first, so an empty one forgets the caught interrupt.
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
        return _cmd_list(args)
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

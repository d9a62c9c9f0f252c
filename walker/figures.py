"""Every figure of the paper, regenerated from the bundled scenarios: ``walker figures --out DIR``.

One PNG per paper figure (numbered as in Kasaei et al., IROS 2019) and ``DIR/README.md``, an index
naming each figure, its scenarios and the backend that made each column. Figures from simulation
draw one column (or row group) per backend given with ``--backends``; a backend that cannot run
(``BackendUnavailableError``) is named in the index and left out. Nothing is ever drawn for it.

Figures 4 and 8 are reference plans (planner output, no simulation), so they have no backend.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from walker.atomic import atomic_write_bytes
from walker.errors import BackendUnavailableError, WalkerError
from walker.plots import (
    COLOURS,
    draw_feet,
    plot_quantity,
    plot_support,
    save_figure,
    shade_pushes,
    top_view,
)
from walker.runner import BACKENDS, RunResult, make_backend, run
from walker.scenario import Scenario, load_scenario

__all__ = ["make_figures", "FigureEntry", "FiguresReport", "add_arguments", "run_command"]

PUSH_FORCES_N = (45, 70, 90)
PUSH_DIRECTIONS = ("forward", "backward")
PLANNER_HEIGHTS_M = (0.8, 1.0, 1.2)
PUSH_WINDOW_S = (1.5, 5.5)  # time window of the push-grid panels [s]
HEIGHT_COLOURS = {0.8: "tab:orange", 1.0: "black", 1.2: "tab:cyan"}


@dataclass(frozen=True)
class FigureEntry:
    """One written figure and what made it."""

    paper: str  # "Fig. 7"
    file: str
    caption: str
    scenarios: tuple[str, ...]
    backends: tuple[str, ...]  # () for a reference plan (no simulation)
    notes: tuple[str, ...] = ()


@dataclass
class FiguresReport:
    out_dir: Path
    figures: list[FigureEntry] = field(default_factory=list)
    unavailable: dict[str, str] = field(default_factory=dict)  # backend -> why
    runs: dict[tuple[str, str], RunResult] = field(default_factory=dict)
    failed: dict[tuple[str, str], str] = field(default_factory=dict)  # run raised a WalkerError
    wall_time_s: float = 0.0

    @property
    def paths(self) -> list[Path]:
        return [self.out_dir / f.file for f in self.figures] + [self.out_dir / "README.md"]


class _Runs:
    """Runs each (scenario, backend) once; remembers failures instead of drawing them."""

    def __init__(self, report: FiguresReport, say: Callable[[str], None]) -> None:
        self.report = report
        self.say = say

    def get(self, name: str, backend: str, overrides: Sequence[str] = ()) -> RunResult | None:
        key = (name, backend)
        if key in self.report.runs:
            return self.report.runs[key]
        if key in self.report.failed:
            return None
        t0 = time.perf_counter()
        try:
            result = run(load_scenario(name, list(overrides)), backend=backend)
        except BackendUnavailableError:
            raise
        except WalkerError as exc:
            self.report.failed[key] = str(exc)
            self.say(f"  {name} on {backend}: FAILED ({exc})")
            return None
        self.report.runs[key] = result
        self.say(f"  {name} on {backend}: {result.status} ({time.perf_counter() - t0:.1f} s)")
        return result


def _foot(scenario: Scenario) -> tuple[float, float]:
    return scenario.robot.foot_length, scenario.robot.foot_width


def _planned_duration(name: str) -> float:
    """Length of the scenario's walk with its standing tail [s]: the common time axis."""
    c, plan = _nominal(load_scenario(name))
    return float(plan.time[-1])


def _no_data(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _status(result: RunResult) -> str:
    s = result.summary
    if s["status"] == "ok":
        return "ok"
    return f"{s['status']} at {s['fall_time_s']:.2f} s"


def _legend_below(fig: Figure, ncol: int = 6) -> None:
    handles, labels = {}, []
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.legend([handles[k] for k in labels], labels, loc="outside lower center", ncol=ncol,
               fontsize=7, frameon=False)  # fmt: skip


# -- reference plans (no backend) ---------------------------------------------------------------
def _nominal(scenario: Scenario):
    from walker.control import WalkingController

    c = WalkingController(scenario)
    return c, c.nominal_plan


def _plan_log(controller, plan) -> dict[str, NDArray]:
    """The nominal plan in log form, so the run plotting helpers draw it."""
    return {
        "time": plan.time, "left_foot": plan.left_foot, "right_foot": plan.right_foot,
        "swing_side": plan.swing_side, "zmp_reference": plan.zmp, "com_reference": plan.com,
        "dcm_reference": plan.dcm, "pushes": np.zeros((0, 5)),
    }  # fmt: skip


def _fig4(runs: _Runs, out: Path) -> FigureEntry:
    scenario = load_scenario("ten_steps")
    c, plan = _nominal(scenario)
    log = _plan_log(c, plan)
    foot = _foot(scenario)
    fig = Figure(figsize=(12, 8), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(0.75, 1.25))
    ax = top.subplots()
    fs = c.nominal_footsteps
    draw_feet(ax, np.array([fs.initial_left, fs.initial_right]), "black", "initial feet", foot,
              fill=True)  # fmt: skip
    draw_feet(ax, fs.landings, "tab:gray", "footsteps", foot, numbers=True)
    ax.plot(*plan.zmp.T, color=COLOURS["zmp"], lw=1.0, label="ZMP ref")
    ax.plot(*plan.com.T, color=COLOURS["com"], lw=1.4, label="COM ref")
    ax.plot(*plan.dcm.T, color=COLOURS["dcm"], lw=1.0, label="DCM ref")
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, fs.landings[:, 0].max() + 0.2)
    ax.set_ylim(-0.15, 0.15)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.set_title("footstep plan (top view)", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, ncol=5)
    axes = bottom.subplots(1, 2)
    for a, axis in zip(axes, (0, 1), strict=True):
        plot_support(a, log, axis, foot)
        for q in ("zmp", "com", "dcm"):
            a.plot(plan.time, log[f"{q}_reference"][:, axis], color=COLOURS[q], lw=1.2,
                   label=f"{q.upper()} ref")  # fmt: skip
        a.set_ylabel(f"{'xy'[axis]} [m]")
        a.grid(alpha=0.3)
        a.set_xlim(plan.time[0], plan.time[-1])
        a.set_xlabel("time [s]")
        a.set_title(f"ZMP, COM and DCM references, {('sagittal', 'frontal')[axis]} plane",
                    fontsize=9)  # fmt: skip
    axes[0].legend(loc="upper left", fontsize=7)
    fig.suptitle("Fig. 4: ten-step plan (SD 1 s, SL 0.2 m, SW 0.1 m)", fontsize=10)
    save_figure(fig, out / "fig4_ten_step_plan.png")
    return FigureEntry("Fig. 4", "fig4_ten_step_plan.png",
                       "Ten-step plan: footsteps (top view) and ZMP/COM/DCM references vs time",
                       ("ten_steps",), ())  # fmt: skip


def _fig8(runs: _Runs, out: Path) -> FigureEntry:
    fig = Figure(figsize=(11, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for h in PLANNER_HEIGHTS_M:
        scenario = load_scenario("com_height_error", [f"controller.com_height={h}"])
        c, plan = _nominal(scenario)
        for row, axis in enumerate((0, 1)):
            for col, q in enumerate(("com", "dcm")):
                ax = axes[row, col]
                if h == PLANNER_HEIGHTS_M[0]:
                    ax.step(plan.time, plan.zmp[:, axis], where="post", color="0.6", lw=1.0,
                            label="ZMP ref")  # fmt: skip
                ax.plot(plan.time, getattr(plan, q)[:, axis], color=HEIGHT_COLOURS[h], lw=1.3,
                        label=f"z = {h:.1f} m")  # fmt: skip
    for row, plane in enumerate(("x (sagittal)", "y (frontal)")):
        for col, q in enumerate(("COM", "DCM")):
            ax = axes[row, col]
            ax.set_ylabel(f"{q} {plane} [m]")
            ax.grid(alpha=0.3)
            ax.set_xlim(0, plan.time[-1])
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Fig. 8: references of a 4-step diagonal walk planned for COM height 1 +- 0.2 m",
                 fontsize=10)  # fmt: skip
    save_figure(fig, out / "fig8_com_height_references.png")
    return FigureEntry("Fig. 8", "fig8_com_height_references.png",
                       "Reference COM and DCM (x, y) of the 4-step diagonal walk planned at "
                       "COM heights 0.8, 1.0, 1.2 m (ZMP reference in grey)",
                       ("com_height_error (controller.com_height = 0.8, 1.0, 1.2)",), ())  # fmt: skip


# -- simulation figures ------------------------------------------------------------------------
def _tracking_panel(
    ax: Axes, result: RunResult, axis: int, foot, measured: bool, t_end: float
) -> None:
    log = result.log
    plot_support(ax, log, axis, foot)
    src = (
        ("reference", "estimate", "measured", "true")
        if measured
        else ("reference", "estimate", "true")
    )
    plot_quantity(ax, log, "zmp", axis, ("reference", "desired"))
    plot_quantity(ax, log, "com", axis, src)
    plot_quantity(ax, log, "dcm", axis, src)
    ax.set_xlim(0.0, t_end)  # the same for every backend: a run that stopped early shows it
    shade_pushes(ax, log["pushes"])
    ax.grid(alpha=0.3)


def _tracking_figure(runs, out, backends, scenario_name, number, file, title, measured):
    scenario = load_scenario(scenario_name)
    fig = Figure(figsize=(6.5 * len(backends), 7.0), layout="constrained")
    axes = np.asarray(fig.subplots(2, len(backends), squeeze=False))
    notes = []
    t_end = _planned_duration(scenario_name)
    for col, backend in enumerate(backends):
        result = runs.get(scenario_name, backend)
        for row, axis in enumerate((0, 1)):
            ax = axes[row, col]
            if result is None:
                _no_data(
                    ax, f"{backend}: run failed\n{runs.report.failed[(scenario_name, backend)]}"
                )
                continue
            _tracking_panel(ax, result, axis, _foot(scenario), measured, t_end)
            ax.set_ylabel(f"{'xy'[axis]} ({('sagittal', 'frontal')[axis]}) [m]")
            if row == 0:
                ax.set_title(f"{backend}: {_status(result)}", fontsize=9)
            else:
                ax.set_xlabel("time [s]")
        if result is not None:
            dcm = result.summary["rms_dcm_error_m"]
            notes.append(f"{backend}: {_status(result)}, RMS DCM error x {dcm['x'] * 1e3:.1f} mm, "
                         f"y {dcm['y'] * 1e3:.1f} mm")  # fmt: skip
    _legend_below(fig, ncol=6)
    fig.suptitle(f"{number}: {title}", fontsize=10)
    save_figure(fig, out / file)
    return notes


def _fig6(runs: _Runs, out: Path, backends) -> FigureEntry:
    notes = _tracking_figure(runs, out, backends, "noise", "Fig. 6", "fig6_noise_tracking.png",
                             "tracking with bounded Gaussian measurement noise (|v| <= 0.05 m)",
                             measured=True)  # fmt: skip
    return FigureEntry("Fig. 6", "fig6_noise_tracking.png",
                       "Ten-step walk with measurement noise: ZMP/COM/DCM reference, estimate, "
                       "measurement, truth; sagittal (top) and frontal (bottom)",
                       ("noise",), tuple(backends), tuple(notes))  # fmt: skip


def _fig9(runs: _Runs, out: Path, backends) -> FigureEntry:
    notes = _tracking_figure(runs, out, backends, "com_height_error", "Fig. 9",
                             "fig9_com_height_error.png",
                             "real COM at 1.2 m, planner/estimator/controller assume 1.0 m",
                             measured=False)  # fmt: skip
    return FigureEntry("Fig. 9", "fig9_com_height_error.png",
                       "4-step diagonal walk with a COM-height error: ZMP/COM/DCM reference, "
                       "estimate and truth with the support polygon",
                       ("com_height_error",), tuple(backends), tuple(notes))  # fmt: skip


def _push_panel(ax: Axes, result: RunResult, foot) -> None:
    log = result.log
    lo_t, hi_t = PUSH_WINDOW_S
    keep = (log["time"] >= lo_t) & (log["time"] <= hi_t)
    sub = {k: (v[keep] if np.shape(v)[:1] == np.shape(log["time"]) else v) for k, v in log.items()}
    if not np.any(keep):
        _no_data(ax, "no data in the window")
        return
    plot_support(ax, sub, 0, foot)
    plot_quantity(ax, sub, "zmp", 0, ("reference", "desired"))
    plot_quantity(ax, sub, "com", 0, ("reference", "true"))
    plot_quantity(ax, sub, "dcm", 0, ("reference", "true"))
    ax.set_xlim(lo_t, hi_t)
    shade_pushes(ax, log["pushes"])
    ax.grid(alpha=0.3)
    # The DCM error (mm) on a second axis: in world x a 1 cm jump is hard to see.
    err = ax.twinx()
    err.plot(sub["time"], 1e3 * (sub["dcm_true"][:, 0] - sub["dcm_reference"][:, 0]),
             color="tab:purple", lw=0.9, label="DCM error (right axis)")  # fmt: skip
    err.tick_params(labelsize=7, colors="tab:purple")
    err.set_ylabel("DCM error x [mm]", fontsize=7, color="tab:purple")


def _fig7(runs: _Runs, out: Path, backends) -> FigureEntry:
    rows = [(d, b) for b in backends for d in PUSH_DIRECTIONS]
    fig = Figure(figsize=(15, 3.3 * len(rows) + 0.8), layout="constrained")
    axes = np.asarray(fig.subplots(len(rows), len(PUSH_FORCES_N), squeeze=False))
    notes, names = [], []
    for r, (direction, backend) in enumerate(rows):
        for c, force in enumerate(PUSH_FORCES_N):
            name = f"push_{direction}_{force}"
            names.append(name)
            ax = axes[r, c]
            result = runs.get(name, backend)
            if result is None:
                _no_data(ax, f"{backend}: run failed\n{runs.report.failed[(name, backend)]}")
                continue
            _push_panel(ax, result, _foot(load_scenario(name)))
            sign = "+" if direction == "forward" else "-"
            ax.set_title(f"F = {sign}{force} N ({direction}), {backend}: {_status(result)}; "
                         f"max DCM error {result.summary['max_dcm_error_m'] * 1e3:.1f} mm",
                         fontsize=8)  # fmt: skip
            if c == 0:
                ax.set_ylabel("x (sagittal) [m]")
            if r == len(rows) - 1:
                ax.set_xlabel("time [s]")
            notes.append(f"{name} on {backend}: {_status(result)}, max DCM error "
                         f"{result.summary['max_dcm_error_m'] * 1e3:.1f} mm")  # fmt: skip
    _legend_below(fig, ncol=9)
    fig.suptitle("Fig. 7: 10 ms pushes at the COM at t = 2.5 s while walking (sagittal plane)",
                 fontsize=10)  # fmt: skip
    save_figure(fig, out / "fig7_push_grid.png")
    return FigureEntry("Fig. 7", "fig7_push_grid.png",
                       "Push grid: forward (+) and backward (-) 10 ms pushes of 45, 70, 90 N; "
                       "sagittal ZMP/COM/DCM, support polygon, DCM error on the right axis",
                       tuple(dict.fromkeys(names)), tuple(backends), tuple(notes))  # fmt: skip


def _side_view(ax: Axes, result: RunResult, t_end: float) -> None:
    """Sagittal motion against time: feet, COM and DCM x, planned and adjusted landings."""
    log = result.log
    t = log["time"]
    ax.plot(t, log["left_foot"][:, 0], color="tab:red", lw=0.8, alpha=0.6, label="left foot x")
    ax.plot(t, log["right_foot"][:, 0], color="tab:brown", lw=0.8, alpha=0.6, label="right foot x")
    plot_quantity(ax, log, "com", 0, ("reference", "true"))
    plot_quantity(ax, log, "dcm", 0, ("reference", "measured", "true"))
    times = log["landing_times"]
    k = min(len(times), len(log["footsteps_planned"]))
    ax.plot(times[:k], log["footsteps_planned"][:k, 0], "s", mfc="none", color="tab:gray",
            label="planned landing")  # fmt: skip
    moved = np.linalg.norm(log["footsteps_final"][:k] - log["footsteps_planned"][:k], axis=1) > 1e-4
    if np.any(moved):
        ax.plot(times[:k][moved], log["footsteps_final"][:k, 0][moved], "s", color="tab:purple",
                label="adjusted landing")  # fmt: skip
    ax.plot(times[: len(log["footsteps_landed"])], log["footsteps_landed"][:, 0], "x",
            color="black", label="landed")  # fmt: skip
    ax.set_xlim(0.0, t_end)
    shade_pushes(ax, log["pushes"])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x (sagittal) [m]")
    ax.grid(alpha=0.3)


def _fig11(runs: _Runs, out: Path, backends) -> FigureEntry:
    name = "step_adjust_push_120"
    scenario = load_scenario(name)
    fig = Figure(figsize=(15, 4.2 * len(backends) + 0.8), layout="constrained")
    axes = np.asarray(fig.subplots(len(backends), 2, squeeze=False, width_ratios=(1.5, 1)))
    notes = []
    for r, backend in enumerate(backends):
        result = runs.get(name, backend)
        if result is None:
            for ax in axes[r]:
                _no_data(ax, f"{backend}: run failed\n{runs.report.failed[(name, backend)]}")
            continue
        top_view(axes[r, 0], result.log, _foot(scenario))
        sa = result.summary["step_adjustments"]
        axes[r, 0].set_title(f"top view, {backend}: {_status(result)}; {sa['count']} adjustments "
                             f"of steps {sa['steps_adjusted']} (max {sa['max_offset_m'] * 1e3:.0f} mm)",
                             fontsize=8)  # fmt: skip
        _side_view(axes[r, 1], result, _planned_duration(name))
        axes[r, 1].set_title(f"side view (x vs time), {backend}", fontsize=8)
        notes.append(f"{backend}: {_status(result)}, {sa['count']} step adjustments "
                     f"(steps {sa['steps_adjusted']}), max DCM error "
                     f"{result.summary['max_dcm_error_m'] * 1e3:.1f} mm vs compliance margin "
                     f"{scenario.step_adjustment.margin * 1e3:.0f} mm")  # fmt: skip
    _legend_below(fig, ncol=8)
    fig.suptitle("Fig. 11: online footstep adjustment after a 120 N, 10 ms forward push at 2.5 s",
                 fontsize=10)  # fmt: skip
    save_figure(fig, out / "fig11_step_adjustment.png")
    return FigureEntry("Fig. 11", "fig11_step_adjustment.png",
                       "Step adjustment: top view (planned, adjusted, landed footsteps; COM/DCM "
                       "paths) and side view (feet, COM, DCM x vs time)",
                       (name,), tuple(backends), tuple(notes))  # fmt: skip


# -- the index ----------------------------------------------------------------------------------
def _readme(report: FiguresReport, requested: Sequence[str]) -> str:
    drawn = [b for b in requested if b not in report.unavailable]
    lines = [
        "# Figures of Kasaei et al., IROS 2019, regenerated by walker",
        "",
        f"Made by `walker figures --out {report.out_dir} --backends {','.join(requested)}` "
        f"in {report.wall_time_s:.1f} s. Backends drawn: {', '.join(drawn) or 'none'}.",
        "",
    ]
    for backend, why in report.unavailable.items():
        lines.append(f"- Backend **{backend}** was requested but is unavailable, so it has no "
                     f"column in any figure: {why}")  # fmt: skip
    if report.unavailable:
        lines.append("")
    lines += [
        "| Paper | File | What it shows | Scenario(s) | Backend(s) |",
        "|---|---|---|---|---|",
    ]
    for f in report.figures:
        backends = ", ".join(f.backends) if f.backends else "none (reference plan, no simulation)"
        lines.append(f"| {f.paper} | [{f.file}]({f.file}) | {f.caption} | "
                     f"{', '.join(f'`{s}`' for s in f.scenarios)} | {backends} |")  # fmt: skip
    lines += ["", "## Notes", ""]
    for f in report.figures:
        for note in f.notes:
            lines.append(f"- {f.paper}: {note}")
    for (name, backend), why in report.failed.items():
        lines.append(f"- `{name}` on {backend} raised an error and is not drawn: {why}")
    return "\n".join(lines) + "\n"


def make_figures(
    out_dir: str | Path,
    backends: Sequence[str] = ("lipm",),
    say: Callable[[str], None] | None = None,
) -> FiguresReport:
    """Write every paper figure and ``README.md`` into ``out_dir``.

    Args:
        out_dir: output directory (created).
        backends: simulation backends, one column (or row group) each, in this order.
        say: progress messages (default: none).

    Raises:
        BackendUnavailableError: a backend name is unknown, or no requested backend can run.
    """
    say = say or (lambda _msg: None)
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    backends = list(dict.fromkeys(backends))
    for b in backends:
        if b not in BACKENDS:
            raise BackendUnavailableError(
                f"unknown backend {b!r}; choose from {', '.join(BACKENDS)}"
            )
    report = FiguresReport(out)
    probe = load_scenario("ten_steps")
    for b in backends:
        try:
            make_backend(b, probe)
        except BackendUnavailableError as exc:
            report.unavailable[b] = str(exc)
            say(f"backend {b} unavailable: {exc}")
    available = [b for b in backends if b not in report.unavailable]
    if not available:
        raise BackendUnavailableError(
            "no requested backend can run: "
            + "; ".join(f"{b}: {why}" for b, why in report.unavailable.items())
        )
    runs = _Runs(report, say)
    report.figures.append(_fig4(runs, out))
    report.figures.append(_fig6(runs, out, available))
    report.figures.append(_fig7(runs, out, available))
    report.figures.append(_fig8(runs, out))
    report.figures.append(_fig9(runs, out, available))
    report.figures.append(_fig11(runs, out, available))
    report.wall_time_s = time.perf_counter() - t0
    atomic_write_bytes(out / "README.md", _readme(report, backends).encode())
    return report


# -- command line --------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("figures"), help="output directory")
    p.add_argument(
        "--backends", "--backend", dest="backends", default="lipm",
        help="comma-separated backends, one column each (e.g. lipm,mujoco)",
    )  # fmt: skip


def run_command(args: argparse.Namespace) -> int:
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    report = make_figures(args.out, backends, say=lambda m: print(m, file=sys.stderr))
    for f in report.figures:
        print(f"{f.paper:8s} {report.out_dir / f.file}")
    print(f"index    {report.out_dir / 'README.md'} ({report.wall_time_s:.1f} s)")
    for b, why in report.unavailable.items():
        print(f"note: backend {b} not drawn: {why}")
    return 0

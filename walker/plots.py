"""Plots of one run, like the paper's figures: ZMP/COM/DCM tracking per plane and a top view.

``write_run_plots`` writes three PNGs next to a run's summary.json:

- ``tracking_sagittal.png`` and ``tracking_frontal.png``: ZMP, COM and DCM against time in one
  plane (x forward, y left), each as reference, estimate, measurement and truth; push windows
  shaded; the extent of the support polygon in that plane as a grey band.
- ``footsteps.png``: top view of the planned, adjusted and landed footsteps (soles turned to
  their headings), with the COM, DCM and desired-ZMP paths.

Matplotlib is used through ``matplotlib.figure.Figure`` and the Agg canvas directly (no pyplot, no
display, no global state). Every file is written to a temporary name in the same directory and
renamed, so a reader sees either the old picture or the whole new one.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from numpy.typing import NDArray

from walker.atomic import atomic_path

__all__ = [
    "write_run_plots", "save_figure", "support_bounds", "plot_quantity", "plot_support",
    "shade_pushes", "top_view", "draw_feet", "tracking_figure", "footsteps_figure", "STYLE",
]  # fmt: skip

DPI = 110

# One colour per quantity, one line style per source: the same in every figure.
COLOURS = {"zmp": "tab:red", "com": "tab:green", "dcm": "tab:blue"}
STYLE: dict[str, dict[str, Any]] = {
    "reference": {"linestyle": "--", "linewidth": 1.6, "alpha": 0.9},
    "desired": {"linestyle": "-", "linewidth": 1.1},
    "estimate": {"linestyle": "-", "linewidth": 1.1},
    "true": {"linestyle": ":", "linewidth": 1.6, "color": "black", "alpha": 0.8},
    "measured": {"linestyle": "-", "linewidth": 0.5, "alpha": 0.3},
}
PLANES = (("x", 0, "sagittal"), ("y", 1, "frontal"))
PUSH_COLOUR, SUPPORT_COLOUR = "tab:orange", "0.85"
PLANNED_COLOUR, ADJUSTED_COLOUR, LANDED_COLOUR = "tab:gray", "tab:purple", "black"
# Adjusted landings closer than this to the planned ones are not drawn as adjusted [m].
ADJUSTED_TOLERANCE_M = 1e-4


def save_figure(fig: Figure, path: Path) -> Path:
    """Save ``fig`` as PNG at ``path`` atomically (temporary file in the same directory, rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, bbox_inches="tight")
    return path


def support_bounds(
    left_foot: NDArray[np.float64],
    right_foot: NDArray[np.float64],
    swing_side: NDArray[np.int64],
    axis: int,
    foot_length_m: float,
    foot_width_m: float,
    left_yaw: NDArray[np.float64] | None = None,
    right_yaw: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper extent of the support polygon along ``axis`` (0 x, 1 y) at each tick [m].

    A foot is on the ground unless it is the swing foot (``swing_side`` 1 left, -1 right, 0 none).
    A sole turned by ``yaw`` [rad] reaches ``|cos| L / 2 + |sin| W / 2`` along x and
    ``|sin| L / 2 + |cos| W / 2`` along y from its centre.
    """
    half = 0.5 * (foot_length_m if axis == 0 else foot_width_m)
    halves = []
    for yaw in (left_yaw, right_yaw):
        if yaw is None or not np.any(yaw):
            halves.append(half)
            continue
        c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
        along, across = (c, s) if axis == 0 else (s, c)
        halves.append(0.5 * (along * foot_length_m + across * foot_width_m))
    left_on, right_on = swing_side != 1, swing_side != -1
    lx, rx = left_foot[:, axis], right_foot[:, axis]
    lh, rh = halves
    lo = np.minimum(np.where(left_on, lx - lh, np.inf), np.where(right_on, rx - rh, np.inf))
    hi = np.maximum(np.where(left_on, lx + lh, -np.inf), np.where(right_on, rx + rh, -np.inf))
    return lo, hi


def shade_pushes(ax: Axes, pushes: NDArray[np.float64], label: bool = True) -> None:
    """Shade each push window [time, duration, fx, fy, fz]; widen very short ones to be visible."""
    lo, hi = ax.get_xlim()
    min_width = 0.004 * (hi - lo)
    for i, (t, d, *_force) in enumerate(np.asarray(pushes).reshape(-1, 5)):
        w = max(d, min_width)
        ax.axvspan(
            t,
            t + w,
            color=PUSH_COLOUR,
            alpha=0.35,
            lw=0,
            label="push" if label and i == 0 else None,
        )
        ax.set_xlim(lo, hi)


def plot_quantity(
    ax: Axes,
    log: Mapping[str, NDArray],
    quantity: str,
    axis: int,
    sources: tuple[str, ...] = ("reference", "estimate", "measured", "true"),
    label_prefix: str = "",
) -> None:
    """Draw ``quantity`` ("zmp", "com" or "dcm") in plane ``axis`` against time, one line a source.

    The ZMP has no estimate or truth in the log: its sources are reference, desired, measured.
    """
    t = log["time"]
    names = {"estimate": "est", "measured": "meas", "reference": "ref", "desired": "desired"}
    for src in sources:
        key = f"{quantity}_{src}"
        if key not in log:
            continue
        style = {"color": COLOURS[quantity], **STYLE[src]}
        # The truth is drawn alike for every quantity (black dotted): one legend entry for all.
        label = "true" if src == "true" else f"{label_prefix}{quantity.upper()} {names[src]}"
        ax.plot(t, log[key][:, axis], label=label, **style)


def plot_support(ax: Axes, log: Mapping[str, NDArray], axis: int, foot: tuple[float, float]):
    lo, hi = support_bounds(
        log["left_foot"], log["right_foot"], log["swing_side"], axis, *foot,
        log.get("left_foot_yaw"), log.get("right_foot_yaw"),
    )  # fmt: skip
    ax.fill_between(
        log["time"], lo, hi, color=SUPPORT_COLOUR, lw=0, step="post", label="support polygon"
    )


def tracking_figure(
    log: Mapping[str, NDArray],
    axis: int,
    title: str,
    foot: tuple[float, float],
) -> Figure:
    """Stacked panels of one plane against time: ZMP, COM, DCM, and their errors (zoomed in)."""
    fig = Figure(figsize=(10, 9.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True, height_ratios=(1, 1, 1, 0.8))
    rows = (
        ("zmp", ("reference", "desired", "measured")),
        ("com", ("reference", "estimate", "measured", "true")),
        ("dcm", ("reference", "estimate", "measured", "true")),
    )
    plane = "xy"[axis]
    for ax, (quantity, sources) in zip(axes[:3], rows, strict=True):
        plot_support(ax, log, axis, foot)
        plot_quantity(ax, log, quantity, axis, sources)
        ax.set_xlim(log["time"][0], log["time"][-1])
        shade_pushes(ax, log["pushes"])
        ax.set_ylabel(f"{quantity.upper()} {plane} [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    err = axes[3]
    t = log["time"]
    for quantity, src in (("zmp", "desired"), ("com", "true"), ("dcm", "true")):
        e = log[f"{quantity}_{src}"][:, axis] - log[f"{quantity}_reference"][:, axis]
        err.plot(
            t, 1000 * e, color=COLOURS[quantity], lw=1.0, label=f"{quantity.upper()} {src} - ref"
        )
    err.axhline(0.0, color="0.5", lw=0.6)
    shade_pushes(err, log["pushes"])
    err.set_ylabel(f"error {plane} [mm]")
    err.grid(alpha=0.3)
    err.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    return fig


def draw_feet(
    ax: Axes,
    centres: NDArray[np.float64],
    colour: str,
    label: str,
    foot: tuple[float, float],
    fill: bool = False,
    numbers: bool = False,
    yaws: NDArray[np.float64] | None = None,
) -> None:
    """Draw foot soles centred at ``centres`` (k, 2) on a top view, turned by ``yaws`` (k,)
    [rad] about their centres (axis-aligned without)."""
    length, width = foot
    centres = np.asarray(centres).reshape(-1, 2)
    yaws = np.zeros(len(centres)) if yaws is None else np.asarray(yaws, dtype=float).reshape(-1)
    for i, ((x, y), yaw) in enumerate(zip(centres, yaws, strict=True)):
        ax.add_patch(
            Rectangle(
                (x - 0.5 * length, y - 0.5 * width), length, width,
                angle=float(np.degrees(yaw)), rotation_point="center",
                facecolor=colour if fill else "none", edgecolor=colour,
                alpha=0.35 if fill else 0.9, lw=1.2, label=label if i == 0 else None,
            )
        )  # fmt: skip
        if numbers:  # at the toe, clear of the landing marker at the centre
            ax.annotate(
                str(i + 1),
                (x + 0.35 * length * np.cos(yaw), y + 0.35 * length * np.sin(yaw)),
                ha="center",
                va="center",
                fontsize=7,
                color=colour,
            )


def top_view(
    ax: Axes,
    log: Mapping[str, NDArray],
    foot: tuple[float, float],
) -> None:
    """Footsteps (initial, planned, adjusted, landed) and the COM, DCM, ZMP paths from above."""
    initial = np.array([log["left_foot"][0, :2], log["right_foot"][0, :2]])
    initial_yaw = None
    if "left_foot_yaw" in log and len(log["left_foot_yaw"]):
        initial_yaw = np.array([log["left_foot_yaw"][0], log["right_foot_yaw"][0]])
    draw_feet(ax, initial, LANDED_COLOUR, "initial feet", foot, fill=True, yaws=initial_yaw)
    planned, final = log["footsteps_planned"], log["footsteps_final"]
    planned_yaw = log.get("footsteps_planned_yaw")
    final_yaw = log.get("footsteps_final_yaw")
    draw_feet(ax, planned, PLANNED_COLOUR, "planned", foot, numbers=True, yaws=planned_yaw)
    moved = np.linalg.norm(final - planned, axis=1) > ADJUSTED_TOLERANCE_M
    if np.any(moved):
        yaws = None if final_yaw is None else np.asarray(final_yaw)[moved]
        draw_feet(ax, final[moved], ADJUSTED_COLOUR, "adjusted", foot, fill=True, yaws=yaws)
    landed = log["footsteps_landed"]
    if len(landed):
        ax.plot(landed[:, 0], landed[:, 1], "x", color=LANDED_COLOUR, ms=5, label="landed")
    ax.plot(*log["zmp_desired"].T, color=COLOURS["zmp"], lw=0.8, label="ZMP desired")
    ax.plot(*log["com_true"].T, color=COLOURS["com"], lw=1.4, label="COM")
    ax.plot(*log["dcm_true"].T, color=COLOURS["dcm"], lw=1.0, label="DCM")
    for t, _d, fx, fy, _fz in np.asarray(log["pushes"]).reshape(-1, 5):
        i = min(int(np.searchsorted(log["time"], t)), len(log["time"]) - 1)
        x, y = log["com_true"][i]
        scale = 0.15 / max(np.hypot(fx, fy), 1e-9)  # a fixed-length arrow: the direction matters
        ax.annotate(
            f"{np.hypot(fx, fy):.0f} N",
            xy=(x, y), xytext=(x - fx * scale, y - fy * scale), fontsize=7, color=PUSH_COLOUR,
            arrowprops={"arrowstyle": "->", "color": PUSH_COLOUR, "lw": 1.5},
        )  # fmt: skip
    points = np.vstack([initial, planned, final, log["com_true"], log["dcm_true"]])
    lo, hi = points.min(axis=0) - 0.12, points.max(axis=0) + 0.12
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)


def footsteps_figure(
    log: Mapping[str, NDArray],
    title: str,
    foot: tuple[float, float],
) -> Figure:
    span = np.ptp(np.vstack([log["footsteps_planned"], log["com_true"]]), axis=0) + 0.3
    fig = Figure(
        figsize=(10, float(np.clip(9 * span[1] / span[0], 2.0, 7.0)) + 1.0), layout="constrained"
    )
    ax = fig.subplots()
    top_view(ax, log, foot)
    fig.legend(loc="outside lower center", fontsize=7, ncol=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    return fig


def _unpack(result_or_log_and_summary: Any) -> tuple[Mapping[str, NDArray], Mapping[str, Any]]:
    if hasattr(result_or_log_and_summary, "log") and hasattr(result_or_log_and_summary, "summary"):
        return result_or_log_and_summary.log, result_or_log_and_summary.summary
    log, summary = result_or_log_and_summary
    return log, summary


def _title(summary: Mapping[str, Any]) -> str:
    status = summary.get("status", "?")
    if status != "ok":
        status = f"{status.upper()} at t = {summary.get('fall_time_s') or 0:.2f} s"
    return f"{summary.get('scenario', '?')} on {summary.get('backend', '?')}: {status}"


def write_run_plots(
    result_or_log_and_summary: Any,
    out_dir: Path,
    foot_length_m: float | None = None,
    foot_width_m: float | None = None,
) -> list[Path]:
    """Write a run's plots into ``out_dir`` (beside its summary.json); returns the paths written.

    Args:
        result_or_log_and_summary: a ``walker.RunResult`` or a ``(log, summary)`` pair, e.g. the
            arrays of a saved log.npz and the dict of its summary.json.
        out_dir: directory to write ``tracking_sagittal.png``, ``tracking_frontal.png`` and
            ``footsteps.png`` into (created if needed).
        foot_length_m: sole length for the support polygon [m] (default: the summary's
            ``robot.foot_length_m``, the scenario's robot.foot_length).
        foot_width_m: sole width [m] (default: the summary's ``robot.foot_width_m``).
    """
    log, summary = _unpack(result_or_log_and_summary)
    out_dir = Path(out_dir)
    robot = summary.get("robot", {})
    foot = (
        foot_length_m if foot_length_m is not None else float(robot["foot_length_m"]),
        foot_width_m if foot_width_m is not None else float(robot["foot_width_m"]),
    )
    title = _title(summary)
    written = []
    for _name, axis, plane in PLANES:
        fig = tracking_figure(log, axis, f"{title} - {plane} plane", foot)
        written.append(save_figure(fig, out_dir / f"tracking_{plane}.png"))
    written.append(save_figure(footsteps_figure(log, title, foot), out_dir / "footsteps.png"))
    return written

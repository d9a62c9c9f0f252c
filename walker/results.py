"""Writing a run's results: summary.json and log.npz, each written to a temporary name and renamed."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from walker.atomic import atomic_write_bytes
from walker.runner import RunResult

__all__ = ["save_result", "atomic_write_bytes", "format_summary"]


def save_result(result: RunResult, out_dir: Path) -> list[Path]:
    """Write ``summary.json`` and ``log.npz`` into ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    buf = io.BytesIO()
    np.savez_compressed(buf, **result.log)
    log_path = out_dir / "log.npz"
    atomic_write_bytes(log_path, buf.getvalue())
    summary_path = out_dir / "summary.json"
    text = json.dumps(result.summary, indent=2, sort_keys=False) + "\n"
    atomic_write_bytes(summary_path, text.encode())
    return [summary_path, log_path]


def format_summary(s: dict) -> str:
    """A few human lines about a run."""
    if s["status"] == "ok":
        verdict = "walked without falling"
    else:
        verdict = f"{s['status'].upper()} at t = {s['fall_time_s']:.3f} s ({s['failure_reason']})"
    dcm, zmp = s["rms_dcm_error_m"], s["rms_zmp_error_m"]
    sa = s["step_adjustments"]
    lines = [
        f"{s['scenario']} on {s['backend']} (seed {s['seed']}): {verdict}",
        f"  steps taken {s['steps_taken']}/{s['steps_planned']}, simulated {s['sim_time_s']:.2f} s "
        f"in {s['wall_time_s']:.2f} s ({s['realtime_factor']:.1f}x real time)",
        f"  DCM tracking RMS x {dcm['x'] * 1000:.2f} mm, y {dcm['y'] * 1000:.2f} mm; "
        f"ZMP offset from reference RMS x {zmp['x'] * 1000:.2f} mm, y {zmp['y'] * 1000:.2f} mm",
        f"  max landing error {s['max_landing_error_m'] * 1000:.2f} mm; "
        f"ZMP demand left the support polygon: {'yes' if s['zmp_demand_left_support'] else 'no'}; "
        f"step adjustments {sa['count']} (max offset {sa['max_offset_m'] * 1000:.1f} mm)",
    ]
    if s.get("plan_turns"):
        lines.append(
            f"  max landing heading error {s['max_landing_heading_error_deg']:.2f} deg; final "
            f"heading {s['final_heading_deg']:.1f} deg (planned {s['planned_final_heading_deg']:.1f}"
            f" deg), error {s['final_heading_error_deg']:.2f} deg"
        )
    lines += _push_lines(s["pushes"])
    return "\n".join(lines)


LISTED_PUSHES = 4  # more pushes than this (a recorded mouse drag: one per tick) print as one line


def _push_lines(pushes: list[dict]) -> list[str]:
    """One line per push, or for many pushes one line that sums them up."""

    def impulse(p: dict) -> float:
        return abs(p["impulse_ns"][0]) + abs(p["impulse_ns"][1])

    if len(pushes) > LISTED_PUSHES:
        peak = max(math.hypot(*p["force_n"]) for p in pushes)
        return [
            f"  {len(pushes)} pushes from {pushes[0]['time_s']:.3f} to "
            f"{max(p['time_s'] + p['duration_s'] for p in pushes):.3f} s: peak {peak:.0f} N, "
            f"impulse {sum(impulse(p) for p in pushes):.3f} N s in all (each in summary.json)"
        ]
    lines = []
    for p in pushes:
        f = p["force_n"]
        lines.append(
            f"  push at {p['time_s']:.3f} s for {p['duration_s'] * 1000:.0f} ms: "
            f"[{f[0]:g}, {f[1]:g}, {f[2]:g}] N, impulse {impulse(p):.3f} N s"
        )
    return lines

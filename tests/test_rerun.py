"""``walker run --rerun``: the recording read back with Rerun's own reader; the walk unchanged."""

from __future__ import annotations

import collections
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from walker.cli import main

# ten_steps pushed at 2.5 s with step adjustment on (the paper's Fig. 11 settings), so that the
# recording has pushes and step adjustments as well
PUSHED = [
    "--set", "step_adjustment.enabled=true", "--set", "step_adjustment.prediction=support",
    "--set", "step_adjustment.margin=0.025", "--set", "pushes.0.time=2.5",
    "--set", "pushes.0.force=[120.0, 0.0, 0.0]",
]  # fmt: skip


def _entities(path: Path) -> tuple[dict[str, int], set[str]]:
    """Rows per entity on the timeline, and the static entities, as Rerun reads the file."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = collections.Counter()
    static: set[str] = set()
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            assert chunk.timeline_names == ["sim_time"], chunk.entity_path
            rows[chunk.entity_path] += chunk.num_rows
    return dict(rows), static


def test_rrd_of_ten_steps_holds_every_signal(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    rrd = tmp_path / "ten.rrd"
    out = tmp_path / "run"
    assert main(["run", "ten_steps", "--no-plots", "--out", str(out), "--rerun", str(rrd),
                 *PUSHED]) == 0  # fmt: skip
    with np.load(out / "log.npz") as z:
        log = {k: z[k] for k in z.files}
    n = len(log["time"])
    rows, static = _entities(rrd)
    # the run beside the recording is the run without it, bit for bit
    plain = tmp_path / "plain"
    assert main(["run", "ten_steps", "--no-plots", "--out", str(plain), *PUSHED]) == 0
    with np.load(plain / "log.npz") as z:
        assert set(z.files) == set(log)
        for key in z.files:
            assert np.array_equal(z[key], log[key], equal_nan=z[key].dtype.kind == "f"), key
    for quantity, labels in (("zmp", ("reference", "desired", "measured")),
                             ("com", ("reference", "measured")),
                             ("dcm", ("reference", "measured"))):  # fmt: skip
        for plane in ("x", "y"):
            for label in labels:
                assert rows[f"/signals/{quantity}/{plane}/{label}"] == n
    for quantity in ("com", "dcm", "zmp"):
        assert rows[f"/world/{quantity}"] == n
    bodies = [e for e in rows if e.startswith("/world/robot/")]
    assert "/world/robot/pelvis" in bodies and len(bodies) >= 13
    assert all(rows[e] == n for e in bodies)
    shapes = [e for e in static if e.startswith("/world/robot/") and "/geom_" in e]
    assert {e.rsplit("/", 1)[0] for e in shapes} == set(bodies)  # every body has its shapes
    assert {"/world/footsteps/planned", "/world/footsteps/final"} <= static
    assert rows["/world/footsteps/landed"] == len(log["landing_times"]) == 10
    # the push (its arrow, then its clearing) and each step adjustment
    assert len(log["pushes"]) == 1 and rows["/world/pushes"] == 2
    adjustments = len(log["adjustments"])
    assert adjustments > 0
    assert rows["/signals/step_adjustment/x"] == rows["/signals/step_adjustment/y"] == adjustments
    joints = {e.split("/")[2] for e in rows if e.startswith("/joints/")}
    assert len(joints) == 12
    for joint in joints:
        assert rows[f"/joints/{joint}/target"] == rows[f"/joints/{joint}/measured"] == n


def test_lipm_recording_has_no_bodies(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    rrd = tmp_path / "lipm.rrd"
    args = ["run", "ten_steps", "--backend", "lipm", "--set", "gait.steps=4", "--no-plots",
            "--out", str(tmp_path / "run"), "--rerun", str(rrd)]  # fmt: skip
    assert main(args) == 0
    rows, _ = _entities(rrd)
    with np.load(tmp_path / "run" / "log.npz") as z:
        assert rows["/signals/dcm/x/measured"] == len(z["time"]) > 0
    assert not any(e.startswith(("/world/robot", "/joints")) for e in rows)


def test_without_rerun_the_flag_is_refused(tmp_path: Path) -> None:
    """Rerun hidden from the interpreter: exit 2, naming the install command, nothing written."""
    out, rrd = tmp_path / "run", tmp_path / "x.rrd"
    code = (
        "import sys; sys.modules['rerun'] = None\n"
        "from walker.cli import main\n"
        f"sys.exit(main(['run', 'ten_steps', '--backend', 'lipm', '--out', {str(out)!r}, "
        f"'--rerun', {str(rrd)!r}]))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "pip install" in r.stderr and "walker[rerun]" in r.stderr
    assert not out.exists() and not rrd.exists()

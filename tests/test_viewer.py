"""``walker view`` under an X server (Xvfb when there is no display).

The window is read back from the X server itself (``xwd -root``), keys are sent to it as X
events (``xdotool``): what is checked is what the viewer drew and what it did with a key. Skipped
only where there is no X server to be had (no DISPLAY, no Xvfb) and ``CI`` is unset; in CI a
missing X server, xwd or xdotool fails.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

# one worker runs them all (the module's Xvfb, and the real-time test not beside itself)
pytestmark = pytest.mark.xdist_group("viewer")
REPO = Path(__file__).resolve().parents[1]


def _unavailable(what: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{what} (CI installs xvfb, x11-apps and xdotool: see .ci/run)")
    pytest.skip(what)


@pytest.fixture(scope="module")
def display():
    """An X display: $DISPLAY, or a private Xvfb for this module."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if shutil.which("Xvfb") is None:
        _unavailable("no X server: DISPLAY is unset and Xvfb is not installed")
    for number in range(90, 110):
        if (
            not Path(f"/tmp/.X11-unix/X{number}").exists()
            and not Path(f"/tmp/.X{number}-lock").exists()
        ):
            break
    name = f":{number}"
    proc = subprocess.Popen(
        ["Xvfb", name, "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    # Stopped when pytest exits, after GLFW has closed its connection (GLFW registers its own
    # atexit clean-up when this module's viewer opens, later, so it runs first): an X server
    # gone under a live connection ends the process with an X I/O error.
    atexit.register(_stop, proc)
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{number}").exists():
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"Xvfb {name} did not start")
    yield name


def _stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    proc.wait(timeout=10)


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        _unavailable(f"{name} is not installed")
    return path


def grab(display: str) -> np.ndarray:
    """The X screen as (height, width, 3) RGB, from ``xwd -root`` (a ZPixmap, 24 or 32 bits)."""
    raw = subprocess.run(
        [_tool("xwd"), "-root", "-silent", "-display", display], check=True, capture_output=True
    ).stdout
    h = struct.unpack(">25I", raw[:100])
    header, width, height, byte_order, bits, line, ncolors = (
        h[0], h[4], h[5], h[7], h[11], h[12], h[19],
    )  # fmt: skip
    assert h[2] == 2 and bits in (24, 32), h  # ZPixmap, true colour
    size = bits // 8
    rows = np.frombuffer(raw, np.uint8, count=height * line, offset=header + 12 * ncolors)
    px = rows.reshape(height, line)[:, : width * size].reshape(height, width, size)
    return np.ascontiguousarray(px[:, :, [2, 1, 0]] if byte_order == 0 else px[:, :, -3:])


def _env(display: str) -> dict[str, str]:
    return {**os.environ, "DISPLAY": display, "PYTHONPATH": str(REPO)}


def _load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _assert_replays(rec: Path, replay: Path, env: dict[str, str], status: str = "ok") -> None:
    """``walker run REC/scenario.toml`` reproduces the recorded log bit for bit (and exits as a
    run that ends in ``status`` does)."""
    r = subprocess.run(
        [sys.executable, "-m", "walker.cli", "run", str(rec / "scenario.toml"), "--no-plots",
         "--out", str(replay)],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == (0 if status == "ok" else 1), r.stderr
    _assert_same_logs(rec / "log.npz", replay / "log.npz")


def _assert_same_logs(a: Path, b: Path) -> None:
    la, lb = _load(a), _load(b)
    assert set(la) == set(lb)
    for key in la:
        assert np.array_equal(la[key], lb[key], equal_nan=la[key].dtype.kind == "f"), key


@pytest.mark.parametrize("display_env", [None, "unreachable"])
def test_without_a_display_view_exits_2_naming_display(tmp_path: Path, display_env) -> None:
    """DISPLAY unset, or naming a display with no X server: exit 2, nothing written."""
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["PYTHONPATH"] = str(REPO)
    if display_env is not None:
        free = next(n for n in range(150, 200) if not Path(f"/tmp/.X11-unix/X{n}").exists())
        env["DISPLAY"] = f":{free}"
    out = tmp_path / "rec"
    r = subprocess.run(
        [sys.executable, "-m", "walker.cli", "view", "ten_steps", "--record", str(out)],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "DISPLAY" in r.stderr and "--video" in r.stderr
    assert not out.exists()


def test_view_draws_the_robot_takes_a_key_push_and_replays(display: str, tmp_path: Path) -> None:
    """The window shows the walk (not blank, and moving), the up key pushes it forward at half
    the LIPM bound, the push is in the run's summary and log, and the recorded scenario replays
    headless bit for bit."""
    xdotool = _tool("xdotool")
    _tool("xwd")
    rec = tmp_path / "rec"
    proc = subprocess.Popen(
        [sys.executable, "-m", "walker.cli", "view", "ten_steps", "--set", "gait.steps=3",
         "--record", str(rec), "--quit-at-end"],
        env=_env(display), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        found = subprocess.run(
            [xdotool, "search", "--sync", "--onlyvisible", "--name", "MuJoCo"],
            env=_env(display), capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        window = found.stdout.split()[0]
        time.sleep(1.5)  # standing, then the first step
        first = grab(display)
        subprocess.run([xdotool, "key", "--window", window, "Up"], env=_env(display), check=True)
        time.sleep(1.0)
        second = grab(display)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    for image in (first, second):
        assert image.std() > 10.0  # drawn: not one colour
    changed = np.any(first != second, axis=2)
    assert changed.mean() > 0.01, changed.mean()  # the robot walked and the camera followed
    summary = json.loads((rec / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["steps_taken"] == 3
    (push,) = summary["pushes"]  # ten_steps schedules none: this is the key's
    assert push["point"] == "com" and push["duration_s"] == pytest.approx(0.01)
    fx, fy, fz = push["force_n"]
    assert fx > 100.0 and fy == fz == 0.0  # forward (the plan heads along +x)
    from walker.push.bound import push_bound
    from walker.scenario import load_scenario

    bound = push_bound(load_scenario("ten_steps", ["gait.steps=3"]), 0.0, push["time_s"], 0.01)
    assert fx == pytest.approx(0.5 * bound.force_n, rel=1e-12)
    log = _load(rec / "log.npz")
    assert log["pushes"].shape == (1, 5) and np.any(log["push_force"][:, 0] > 100.0)
    _assert_replays(rec, tmp_path / "replay", _env(display))


def test_a_mouse_drag_in_the_window_reaches_the_walk_as_pushes(
    display: str, tmp_path: Path
) -> None:
    """A real X mouse: a double-click on the robot at the window's centre (the tracking
    camera looks at the COM) selects a body, a ctrl+right-drag pulls it; the walk gets one push
    per tick of the drag on that body, and the recorded scenario replays them bit for bit.
    Whether it walks on is not asserted: the drag lands at a time (and phase) the machine's pace
    decides, and ten_steps, without step adjustment, falls from some of them (of three such
    drags here, of about 40 N for 0.2 s at 3.5-3.8 s, one fell); the pelvis test holds
    recovery."""
    xdotool = _tool("xdotool")
    env = _env(display)
    rec = tmp_path / "rec"
    proc = subprocess.Popen(
        [sys.executable, "-m", "walker.cli", "view", "ten_steps", "--set", "gait.steps=4",
         "--record", str(rec), "--quit-at-end"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        found = subprocess.run(
            [xdotool, "search", "--sync", "--onlyvisible", "--name", "MuJoCo"],
            env=env, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        window = found.stdout.split()[0]
        shape = subprocess.run(
            [xdotool, "getwindowgeometry", "--shell", window], env=env, capture_output=True,
            text=True, check=True,
        ).stdout  # fmt: skip
        size = dict(line.split("=") for line in shape.split())
        x, y = int(size["WIDTH"]) // 2, int(size["HEIGHT"]) // 2
        time.sleep(3.0)

        def xdo(*args: str) -> None:
            subprocess.run([xdotool, *args], env=env, check=True)

        xdo("mousemove", "--window", window, str(x), str(y))
        xdo("click", "--repeat", "2", "--delay", "80", "1")  # select
        time.sleep(0.3)
        xdo("keydown", "ctrl")
        xdo("mousedown", "3")
        for _ in range(4):
            xdo("mousemove_relative", "--", "3", "0")
            time.sleep(0.04)
        xdo("mouseup", "3")
        xdo("keyup", "ctrl")
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    summary = json.loads((rec / "summary.json").read_text())
    assert proc.returncode == (0 if summary["status"] == "ok" else 1), stderr
    pushes = summary["pushes"]
    most = max((float(np.linalg.norm(p["force_n"])) for p in pushes), default=0.0)
    start = pushes[0]["time_s"] if pushes else None
    print(
        f"{len(pushes)} pushes on {sorted({p['point'] for p in pushes})} from {start} s, "
        f"at most {most:.0f} N: {summary['status']} {summary['failure_reason']}"
    )
    assert len(pushes) >= 10, stdout
    from walker.scenario import load_scenario

    bodies = set(load_scenario("ten_steps").robot_model.body_names)
    assert {p["point"] for p in pushes} <= bodies  # on a body of the robot, not the COM
    assert all(p["duration_s"] == pytest.approx(0.005) for p in pushes)  # one tick each
    assert max(np.linalg.norm(p["force_n"]) for p in pushes) > 1.0
    _assert_replays(rec, tmp_path / "replay", env, summary["status"])


def test_pelvis_drag_is_answered_at_real_time_and_replays(
    display: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ten_steps (step adjustment on) in the viewer for its whole 15 s: paced to the clock,
    never ahead of it, and within 5 % of it once what a loaded machine made the pacing drop is
    counted (how fast the host is belongs to benchmarks, not here); a ctrl+right-drag of the pelvis, made as the viewer makes it
    (``mjv_initPerturb`` on the selected body, then the reference held 2 cm to the robot's right
    of the pelvis as a hand following it would, released after 0.3 s), reaches the walk as
    per-tick pushes; the walk moves its steps (it moves none unpushed) and recovers; the
    recording replays bit for bit."""
    import mujoco

    from walker.runner import run
    from walker.scenario import load_scenario
    from walker.viewer import LiveViewer, ViewOptions, write_recording

    monkeypatch.setenv("DISPLAY", display)
    overrides = ["step_adjustment.enabled=true"]
    scenario = load_scenario("ten_steps", overrides)
    unpushed = run(scenario, "mujoco")
    assert unpushed.summary["step_adjustments"]["count"] == 0
    pelvis = scenario.robot_model.base_body
    offset = np.array([0.0, -0.02, 0.0])  # [m], world frame: to the right of the walk
    drag = {"on": None, "off": None}

    def on_frame(viewer, live) -> None:
        t = live.walk.time
        pert = viewer.perturb
        body = vw.model.body(pelvis).id
        if drag["on"] is None and t >= 3.0:
            with viewer.lock():
                scn = mujoco.MjvScene(vw.model, 2000)
                pert.select = body
                pert.localpos[:] = 0.0
                mujoco.mjv_updateScene(vw.model, vw.data, viewer.opt, pert, viewer.cam,
                                       mujoco.mjtCatBit.mjCAT_ALL, scn)  # fmt: skip
                mujoco.mjv_initPerturb(vw.model, vw.data, scn, pert)
                pert.active = int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
            drag["on"] = t
        if drag["on"] is not None and drag["off"] is None:
            with viewer.lock():  # the mouse held beside the pelvis as it walks
                pert.refselpos[:] = vw.data.xpos[body] + offset
                pert.refpos[:] = vw.data.xipos[body] + offset
                if t >= drag["on"] + 0.3:
                    pert.active = 0
                    drag["off"] = t

    vw = LiveViewer(scenario, None, ViewOptions(quit_at_end=True), on_frame=on_frame)
    live = vw.run()
    ratio, paced = vw.realtime_ratio, vw.paced_ratio
    print(
        f"real-time ratio {ratio:.4f} (paced {paced:.4f}, {vw.lags} lags dropped "
        f"{vw.sim_dropped:.3f} s) over {vw.sim_walked:.2f} s, {vw.frames} frames"
    )
    # the walk never runs ahead of the clock: at most its last tick's 5 ms over the 15 s
    assert ratio <= 1.0 + 1e-3
    assert paced == pytest.approx(1.0, abs=0.05)
    assert (vw.lags == 0) == (vw.sim_dropped == 0.0)
    assert vw.sim_walked > 14.9
    pushes = [p for p in live.live if p.point == pelvis]
    assert len(pushes) == len(live.live) >= 50  # 0.3 s of 5 ms ticks
    assert all(drag["on"] - 0.05 <= p.time <= drag["off"] + 0.05 for p in pushes)
    assert max(np.linalg.norm(p.force) for p in pushes) > 20.0
    result = live.finish()
    assert result.status == "ok" and result.summary["steps_taken"] == 10
    err = np.linalg.norm(result.log["dcm_true"] - result.log["dcm_reference"], axis=1)
    t = result.log["time"]
    before = err[t < drag["on"]].max()
    assert err.max() > 3 * before  # it was pushed
    assert err[t > t[-1] - 2.0].max() < 2 * before + 0.005  # and recovered
    assert result.summary["step_adjustments"]["count"] > 0  # by moving its steps
    assert len(result.summary["pushes"]) == len(pushes)
    rec = tmp_path / "rec"
    write_recording(rec, result, "ten_steps", overrides, live.walk.scenario, live.live)
    _assert_replays(rec, tmp_path / "replay", _env(display))


def test_keys_and_a_fall_without_a_window() -> None:
    """The key handling and the status line, on the viewer's loop without opening its window:
    up pushes forward at half the LIPM bound from the next tick, space pauses, - and = set the
    speed, a fall is reported as one, backspace restarts without the live pushes."""
    from walker.push.bound import push_bound
    from walker.scenario import load_scenario
    from walker.viewer import KEY_BACKSPACE, KEY_EQUAL, KEY_MINUS, KEY_SPACE, KEY_UP, LiveViewer

    scenario = load_scenario("ten_steps", ["gait.steps=3"])
    vw = LiveViewer(scenario)
    walk = vw.live.walk
    while walk.time < 2.0:
        walk.step()
    for key in (KEY_UP, KEY_SPACE, KEY_MINUS):
        vw._on_key(key)
    vw._handle_keys()
    (push,) = vw.live.live
    assert push.time == pytest.approx(walk.time) and push.point == "com"
    bound = push_bound(scenario, 0.0, push.time, 0.01)
    assert push.force == pytest.approx((0.5 * bound.force_n, 0.0, 0.0), rel=1e-12)
    assert vw.paused and vw.speed == 0.25
    vw._on_key(KEY_EQUAL)
    vw._handle_keys()
    assert vw.speed == 1.0 and "walking" in vw.status() and "PAUSED" in vw.status()
    vw.live.push_now((0.0, 3000.0, 0.0), 0.05)  # far beyond what it survives
    while not walk.over:
        walk.step()
    assert walk.status[0] == "fell" and "FELL" in vw.status()
    vw._on_key(KEY_BACKSPACE)
    vw._handle_keys()
    assert vw.live.walk is not walk and vw.live.walk.time == 0.0 and vw.live.live == []
    assert vw.live.walk.scenario.pushes == ()

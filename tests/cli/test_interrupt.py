"""A run stopped by Ctrl-C (SIGINT) or SIGTERM: one line, no traceback, no half-written output.

A real ``walker run`` subprocess walks a long way on the reduced backend; the signal arrives while it
simulates. The output directory holds a complete earlier result, which must survive untouched.
"""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

WALKER = [sys.executable, "-m", "walker.cli"]
LONG_WALK = ["--backend", "lipm", "--set", "gait.steps=1000", "--no-plots"]  # ~35 s of simulation
SIGNAL_AFTER_S = 3.0  # past the imports and the planning, well inside the walk
# On a loaded machine importing walker alone has taken 6-11 s: the signal waits at least this many
# times as long as the earlier one-step run took from start to exit (imports included).
STARTUP_FACTOR = 1.5
EXIT_WITHIN_S = 30.0


def _default_sigint() -> None:
    """In the child: SIGINT back to its default. A shell without job control starts background
    jobs with SIGINT ignored, the child inherits that, and Python then keeps ignoring it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _snapshot(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


@pytest.fixture
def earlier_result(tmp_path):
    """OUT holding a complete result of a short earlier run."""
    out = tmp_path / "out"
    t0 = time.perf_counter()
    r = subprocess.run(
        [*WALKER, "run", "--backend", "lipm", "--set", "gait.steps=1", "--no-plots", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return out, _snapshot(out), time.perf_counter() - t0


@pytest.mark.parametrize(
    ("signum", "exit_status", "line"),
    [
        (signal.SIGINT, 130, "walker: interrupted"),
        (signal.SIGTERM, 143, "walker: terminated (SIGTERM)"),
    ],
)
def test_a_signal_mid_run_exits_with_one_line_and_leaves_the_earlier_result_whole(
    earlier_result, signum, exit_status, line
):
    out, before, startup = earlier_result
    proc = subprocess.Popen(
        [*WALKER, "run", *LONG_WALK, "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint,
    )  # fmt: skip
    try:
        time.sleep(max(SIGNAL_AFTER_S, STARTUP_FACTOR * startup))
        assert proc.poll() is None, "the run ended before the signal: make LONG_WALK longer"
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=EXIT_WITHIN_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == exit_status, stderr
    assert stderr == line + "\n"  # one line, no traceback
    assert stdout == ""
    assert _snapshot(out) == before  # nothing replaced, nothing added (no .tmp files)


def test_an_interrupt_caught_after_a_nested_run_still_exits_with_130(tmp_path):
    """CPython flags a KeyboardInterrupt that ends code run through its PyRun_* API (as an
    extension module's init does), although Python catches it later, and a ``python -m`` run
    then dies by SIGINT after a clean exit (status -2): a Ctrl-C during scipy's imports did that
    to 17 of 30 runs of ``python -m walker.cli run``. Here the nested run is made on purpose, then
    the interrupt reaches ``main`` as Ctrl-C's would; the status must still be 130."""
    (tmp_path / "nested_interrupt.py").write_text(
        "import ctypes, sys\n"
        "from walker import cli\n"
        "def dispatch(args):\n"
        "    ctypes.pythonapi.PyRun_SimpleStringFlags(b'raise KeyboardInterrupt', None)\n"
        "    raise KeyboardInterrupt\n"
        "cli._dispatch = dispatch\n"
        "sys.exit(cli.main(['list']))\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "nested_interrupt"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 130, (r.returncode, r.stderr)
    assert r.stderr.endswith("walker: interrupted\n")

"""walker.jit: where compiled kernels are cached, and the WALKER_NO_JIT switch.

Each check runs in a fresh interpreter, since the switch and the cache directory are read when a
kernel module is imported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# A kernel defined in a file of its own (numba caches by source file), called once.
KERNEL_SOURCE = """
from walker.jit import kernel

@kernel
def axpy(a, x, y):
    out = 0.0
    for i in range(x.shape[0]):
        out += a * x[i] + y[i]
    return out
"""

PROBE = """
import json, sys
import numpy as np
sys.path.insert(0, {folder!r})
import probe_kernels
value = probe_kernels.axpy(0.5, np.arange(4.0), np.ones(4))
print(json.dumps({{"value": value, "numba": "numba" in sys.modules,
                   "compiled": hasattr(probe_kernels.axpy, "signatures")}}))
"""


def _probe(tmp_path: Path, env_extra: dict[str, str]) -> dict:
    folder = tmp_path / "src"
    folder.mkdir(exist_ok=True)
    (folder / "probe_kernels.py").write_text(KERNEL_SOURCE)
    env = {k: v for k, v in os.environ.items() if k not in ("WALKER_NO_JIT", "NUMBA_CACHE_DIR")}
    env |= env_extra
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(folder=str(folder))],
        env=env, capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


EXPECTED = sum(0.5 * i + 1.0 for i in range(4))


def test_a_kernel_is_compiled_and_cached_in_the_given_cache_dir(tmp_path):
    cache = tmp_path / "cache"
    got = _probe(tmp_path, {"NUMBA_CACHE_DIR": str(cache)})
    assert got == {"value": EXPECTED, "numba": True, "compiled": True}
    cached = [p.name for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert any(n.endswith(".nbi") for n in cached) and any(n.endswith(".nbc") for n in cached)
    # nothing beside the source: a read-only install would have no writable __pycache__
    assert not any((tmp_path / "src").rglob("*.nbi"))


def test_the_default_cache_is_the_user_cache_dir(tmp_path):
    home = tmp_path / "home"
    got = _probe(tmp_path, {"XDG_CACHE_HOME": str(home / ".cache"), "HOME": str(home)})
    assert got["compiled"]
    assert list((home / ".cache" / "walker" / "numba").rglob("*.nbi"))


@pytest.mark.parametrize("value", ["1", "yes"])
def test_walker_no_jit_runs_the_plain_function_without_numba(tmp_path, value):
    cache = tmp_path / "cache"
    got = _probe(tmp_path, {"WALKER_NO_JIT": value, "NUMBA_CACHE_DIR": str(cache)})
    assert got == {"value": EXPECTED, "numba": False, "compiled": False}
    assert not cache.exists()


def test_walker_no_jit_0_keeps_the_jit(tmp_path):
    got = _probe(tmp_path, {"WALKER_NO_JIT": "0", "NUMBA_CACHE_DIR": str(tmp_path / "c")})
    assert got["compiled"] and got["numba"]


def _walk(tmp_path: Path, name: str, backend: str, no_jit: bool) -> dict:
    """A short walk through ``walker run`` in a fresh process: its log arrays."""
    import numpy as np

    out = tmp_path / name
    env = {k: v for k, v in os.environ.items() if k != "WALKER_NO_JIT"}
    if no_jit:
        env["WALKER_NO_JIT"] = "1"
    cmd = [sys.executable, "-m", "walker.cli", "run", "ten_steps", "--backend", backend,
           "--no-plots", "--out", str(out), "--set", "gait.steps=3",
           "--set", "pushes=[{time=2.5, force=[150.0, 60.0, 0.0], duration=0.01}]"]  # fmt: skip
    subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=600)
    with np.load(out / "log.npz") as log:
        return {k: log[k] for k in log.files}


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["mujoco", "lipm"])
def test_the_compiled_and_the_interpreted_kernels_walk_the_same_bits(tmp_path, backend):
    import numpy as np

    compiled = _walk(tmp_path, "jit", backend, no_jit=False)
    interpreted = _walk(tmp_path, "nojit", backend, no_jit=True)
    assert compiled.keys() == interpreted.keys()
    differ = [
        k for k in compiled if not np.array_equal(compiled[k], interpreted[k], equal_nan=True)
    ]
    assert not differ, f"arrays that differ between the JIT and WALKER_NO_JIT=1: {differ}"
    assert compiled["time"].size > 1000  # the walk ran (3 steps, 5 ms ticks)


COMPILED_PROBE = """
import importlib, json, pkgutil, sys
import walker
walker.run(walker.load_scenario("ten_steps", ["gait.steps=2"]), "mujoco")
kernels = {}
for info in pkgutil.walk_packages(walker.__path__, "walker."):
    if info.name.endswith("_kernels"):
        module = importlib.import_module(info.name)
        found = [v for v in vars(module).values() if hasattr(v, "py_func")]
        kernels[info.name] = [len(getattr(k, "signatures", [])) for k in found]
print(json.dumps({"numba": "numba" in sys.modules, "kernels": kernels}))
"""


def test_a_full_body_walk_runs_compiled_kernels_of_every_kernel_module(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "WALKER_NO_JIT"}
    out = subprocess.run(
        [sys.executable, "-c", COMPILED_PROBE], env=env, capture_output=True, text=True,
        check=True, timeout=600,
    )  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["numba"]
    modules = {"walker.control.tick_kernels", "walker.fullbody.stabilizer_kernels",
               "walker.kinematics.ik_kernels", "walker.sim.mujoco_kernels"}  # fmt: skip
    assert modules <= set(got["kernels"])
    for name, signatures in got["kernels"].items():
        assert any(signatures), f"{name}: no kernel compiled by a full-body walk"


def test_a_lipm_walk_does_not_load_numba():
    """numba's start-up (about 0.3 s a process) would cost a lipm threshold search more than
    kernels could save it: the reduced model's path runs NumPy only (the controller too: the
    runner makes it ``compiled`` for the full body alone)."""
    code = (
        "import sys, walker; walker.run(walker.load_scenario('ten_steps', ['gait.steps=2']), "
        "'lipm'); print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"

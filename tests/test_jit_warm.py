"""walker.jit_warm: the shipped kernel list is a live run's, and a cold cache is compiled once,
on several processes, whatever happens to them.

The checks that need an empty cache run in a fresh interpreter (numba fixes a kernel's cache
directory when its module is imported); the cheapest listed kernels stand in for all of them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from walker import jit_warm
from walker.jit import jit_enabled

fcntl = pytest.importorskip("fcntl")  # the lock; no parallel compile without it

pytestmark = pytest.mark.skipif(not jit_enabled(), reason="compiles kernels (WALKER_NO_JIT set)")

CHEAP = 3  # the listed kernels a fresh-cache check compiles: the quickest ones
TIMEOUT_S = 300


def _cheap() -> list[jit_warm.Entry]:
    return jit_warm.load_entries()[-CHEAP:]


def _fresh(tmp_path: Path, code: str) -> str:
    """``code``'s stdout, run in a new interpreter with an empty kernel cache under tmp_path."""
    env = {k: v for k, v in os.environ.items() if k not in ("WALKER_NO_JIT", jit_warm.ENV_CHILD)}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
        timeout=TIMEOUT_S,
    )  # fmt: skip
    return out.stdout


# The names left uncompiled in a fresh cache after a compile (by ``action``) of the cheap ones.
AFTER = """
import json, sys
from pathlib import Path
from walker import jit_warm
cheap = jit_warm.load_entries()[-{cheap}:]
{action}
print(json.dumps([e.name for e in jit_warm.missing(cheap)]))
"""


def test_shipped_signatures_match_a_live_run_of_both_robots_and_the_lipm_walk() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "walker.jit_record", "--check"], capture_output=True, text=True,
        timeout=TIMEOUT_S,
    )  # fmt: skip
    assert out.returncode == 0, f"stale: run python -m walker.jit_record --write\n{out.stdout}"


def test_every_shipped_signature_reads_back_as_the_numba_types_it_was_written_from() -> None:
    for entry in jit_warm.load_entries():
        for text in entry.signatures:
            assert repr(jit_warm.parse_signature(text)) == text


def test_a_fresh_cache_lacks_the_cheap_kernels_and_holds_them_once_compiled(tmp_path) -> None:
    cheap = [e.name for e in _cheap()]
    assert json.loads(_fresh(tmp_path / "a", AFTER.format(cheap=CHEAP, action=""))) == cheap
    compiled = AFTER.format(cheap=CHEAP, action="jit_warm.compile_entries(cheap)")
    assert json.loads(_fresh(tmp_path / "b", compiled)) == []


def test_parallel_compile_with_a_helper_leaves_every_kernel_cached(tmp_path) -> None:
    action = "jit_warm._compile_in_parallel(cheap, helpers=1)"
    assert json.loads(_fresh(tmp_path, AFTER.format(cheap=CHEAP, action=action))) == []


def test_a_helper_compiles_what_it_claims_and_skips_what_another_process_claimed(
    tmp_path,
) -> None:
    claims = tmp_path / "claims"
    claims.mkdir()
    jit_warm.write_entries(claims / "entries.json", _cheap())
    (claims / "0.claim").touch()  # a process that died with the first kernel claimed
    action = f"jit_warm._child_main([{str(claims)!r}, str(__import__('os').getppid())])"
    left = json.loads(_fresh(tmp_path, AFTER.format(cheap=CHEAP, action=action)))
    assert left == [_cheap()[0].name]
    assert sorted(p.name for p in claims.glob("*.claim")) == [f"{i}.claim" for i in range(CHEAP)]


def test_a_helper_stops_once_its_parent_is_gone(tmp_path) -> None:
    claims = tmp_path / "claims"
    claims.mkdir()
    jit_warm.write_entries(claims / "entries.json", _cheap())
    not_parent = "1"  # init: never this helper's parent
    action = f"jit_warm._child_main([{str(claims)!r}, {not_parent!r}])"
    left = json.loads(_fresh(tmp_path, AFTER.format(cheap=CHEAP, action=action)))
    assert left == [e.name for e in _cheap()]
    assert not list(claims.glob("*.claim"))


def _no_helper(*args, **kwargs):
    raise AssertionError("a helper process was started")


def test_a_warm_cache_starts_no_helper(monkeypatch) -> None:
    cheap = _cheap()
    jit_warm.compile_entries(cheap)  # this process's cache now holds them
    assert jit_warm.missing(cheap) == []
    monkeypatch.setattr(jit_warm, "_WARM", set())  # as a process that has not looked yet
    monkeypatch.setattr(jit_warm, "load_entries", lambda: cheap)
    monkeypatch.setattr(jit_warm, "MIN_MISSING_S", 0.0)
    monkeypatch.setattr(subprocess, "Popen", _no_helper)
    looked = []
    monkeypatch.setattr(jit_warm, "missing", lambda entries: looked.append(1) or [])
    jit_warm.warm_kernels()
    assert looked == [1]
    jit_warm.warm_kernels()  # the next walk of the process: the cache is not looked up again
    assert looked == [1]


@pytest.mark.parametrize("variable", ["WALKER_NO_JIT", jit_warm.ENV_CHILD])
def test_no_helper_starts_without_jit_or_inside_a_helper(monkeypatch, variable) -> None:
    monkeypatch.setenv(variable, "1")
    monkeypatch.setattr(jit_warm, "_WARM", set())
    monkeypatch.setattr(jit_warm, "missing", lambda entries: list(entries))
    monkeypatch.setattr(jit_warm, "MIN_MISSING_S", 0.0)
    monkeypatch.setattr(subprocess, "Popen", _no_helper)
    jit_warm.warm_kernels()


def test_the_cache_lock_waits_for_another_holder_and_gives_up_after_its_wait(
    monkeypatch, tmp_path
) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(jit_warm, "LOCK_WAIT_S", 0.2)
    with jit_warm._cache_lock() as first:
        assert first
        with jit_warm._cache_lock() as second:  # another open file: as another process
            assert not second
    with open(tmp_path / jit_warm.LOCK_NAME, "a") as handle:  # released with its holder
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_a_read_only_cache_directory_gives_no_lock(monkeypatch, tmp_path) -> None:
    tmp_path.chmod(0o500)
    try:
        if os.access(tmp_path, os.W_OK):
            pytest.skip("running as a user who writes anywhere (root)")
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
        with jit_warm._cache_lock() as locked:
            assert not locked
    finally:
        tmp_path.chmod(0o700)

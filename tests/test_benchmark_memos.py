"""The benchmark times each run as a fresh process's: it forgets every memo a walk fills."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

import walker

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "walker_bench_run", ROOT / "benchmarks" / "run.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_benchmark_forgets_every_memo_a_walk_fills_but_the_process_ones() -> None:
    bench = _bench()
    walker.run(walker.load_scenario("ten_steps", ["gait.steps=2"]), "lipm")
    walker.run(walker.load_scenario("ten_steps", ["gait.steps=2"]), "mujoco")
    memos = bench.walk_memos()
    # the walk's own memos are found (a filter that found none would pass vacuously)
    assert {
        "walker.control.estimator._recursion",
        "walker.control.support._hull_vertices",
        "walker.control.lqg._riccati",
        "walker.control.lipm._expm_of_bits",
    } <= set(memos)
    assert any(m.cache_info().currsize for m in memos.values())
    bench._forget_process_memos()
    assert all(m.cache_info().currsize == 0 for m in memos.values())
    for name in bench.PROCESS_MEMOS:  # each kept memo still exists under its name
        module, attr = name.rsplit(".", 1)
        assert hasattr(importlib.import_module(module), attr), name

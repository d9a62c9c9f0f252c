"""Warm-started whole-body IK per control tick versus one mj_step of the same model.

Usage: python benchmarks/bench_ik.py [--json FILE] [--repeats N]

The target trajectory is gait-like and sampled at 200 Hz: the COM sways sinusoidally (5 cm
laterally at 1 Hz, 5 cm fore and aft at 0.5 Hz) and the right sole swings 0.2 m forward along a
0.05 m high arc in one 1 s step and back in the next, so the targets stay continuous. Every tick
solves once, warm-started from the previous tick.
Times are medians over repeats, measured in this process next to mj_step.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from walker.kinematics import IKTargets, WholeBodyIK  # noqa: E402
from walker.model_check import DEFAULT_SCENE_PATH  # noqa: E402

CONTROL_RATE_HZ = 200.0
STEP_DURATION_S = 1.0
STEP_LENGTH_M = 0.2
SWING_HEIGHT_M = 0.05
COM_SWAY_M = 0.05
MJ_STEPS = 1000
PHYSICS_STEPS_PER_TICK = 5  # 1 ms physics under a 200 Hz controller


def gait_targets(ik: WholeBodyIK, n_ticks: int) -> list[IKTargets]:
    home = ik.forward_kinematics(ik.home_configuration())
    targets = []
    for tick in range(n_ticks):
        t = tick / CONTROL_RATE_HZ
        step, remainder = divmod(t, STEP_DURATION_S)
        phase = remainder / STEP_DURATION_S
        progress = phase if int(step) % 2 == 0 else 1.0 - phase  # forward, then back
        com = home.com_world + [
            COM_SWAY_M * np.sin(np.pi * t / STEP_DURATION_S),
            COM_SWAY_M * np.sin(2 * np.pi * t / STEP_DURATION_S),
            0.0,
        ]
        swing = home.right_foot_position + [
            STEP_LENGTH_M * (progress - 0.5),
            0.0,
            SWING_HEIGHT_M * np.sin(np.pi * phase),
        ]
        targets.append(
            IKTargets(
                com_world=com,
                left_foot_position=home.left_foot_position,
                left_foot_rotation=home.left_foot_rotation,
                right_foot_position=swing,
                right_foot_rotation=home.right_foot_rotation,
            )
        )
    return targets


def bench_ik(ik: WholeBodyIK, targets: list[IKTargets]) -> tuple[float, float, int, float]:
    """Median seconds per tick, mean and max iterations, max COM error [m] of one pass."""
    ik.reset()
    ik.solve(targets[0])  # start on the trajectory, as a running controller would
    times, iterations, com_errors = [], [], []
    for target in targets[1:]:
        start = time.perf_counter()
        result = ik.solve_detailed(target)
        times.append(time.perf_counter() - start)
        iterations.append(result.iterations)
        com_errors.append(result.com_error_m)
    return float(np.median(times)), float(np.mean(iterations)), max(iterations), max(com_errors)


def bench_mj_step() -> float:
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE_PATH))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    start = time.perf_counter()
    for _ in range(MJ_STEPS):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / MJ_STEPS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ticks", type=int, default=400, help="control ticks per repeat")
    args = parser.parse_args(argv)

    ik = WholeBodyIK()
    targets = gait_targets(ik, args.ticks)
    ik_runs = [bench_ik(ik, targets) for _ in range(args.repeats)]
    mj_runs = [bench_mj_step() for _ in range(args.repeats)]
    ik_tick = float(np.median([run[0] for run in ik_runs]))
    mj_step = float(np.median(mj_runs))
    results = {
        "control_rate_hz": CONTROL_RATE_HZ,
        "ticks": args.ticks,
        "repeats": args.repeats,
        "ik_solve_per_tick_us": ik_tick * 1e6,
        "ik_mean_iterations": ik_runs[0][1],
        "ik_max_iterations": ik_runs[0][2],
        "ik_max_com_error_m": ik_runs[0][3],
        "mj_step_us": mj_step * 1e6,
        "ik_over_mj_step": ik_tick / mj_step,
        "ik_budget_fraction_at_200hz": ik_tick * CONTROL_RATE_HZ,
        "ik_over_physics_per_tick": ik_tick / (mj_step * PHYSICS_STEPS_PER_TICK),
    }
    print(f"{'quantity':<34}{'value':>12}")
    print(f"{'IK solve per tick (median) [us]':<34}{results['ik_solve_per_tick_us']:>12.1f}")
    print(
        f"{'IK iterations per tick (mean/max)':<34}"
        f"{results['ik_mean_iterations']:>8.2f} / {results['ik_max_iterations']}"
    )
    print(f"{'IK max COM error [m]':<34}{results['ik_max_com_error_m']:>12.1e}")
    print(f"{'mj_step (median) [us]':<34}{results['mj_step_us']:>12.1f}")
    print(f"{'IK / mj_step':<34}{results['ik_over_mj_step']:>12.2f}")
    print(f"{'IK / 5 mj_steps (one tick)':<34}{results['ik_over_physics_per_tick']:>12.2f}")
    print(f"{'IK share of a 5 ms tick':<34}{results['ik_budget_fraction_at_200hz']:>12.3f}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

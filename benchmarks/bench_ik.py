"""Warm-started whole-body IK per control tick versus one mj_step of the same model.

Usage: python benchmarks/bench_ik.py [--json FILE] [--repeats N]

The target trajectory is gait-like and sampled at 200 Hz: the COM sways sinusoidally (5 cm
laterally at 1 Hz, 5 cm fore and aft at 0.5 Hz) and the right sole swings 0.2 m forward along a
0.05 m high arc in one 1 s step and back in the next, so the targets stay continuous. Every tick
solves once, warm-started from the previous tick: with ``solve_detailed`` (Newton to 1e-6) and,
on the same targets, with ``track`` (one Newton step). The two alternate within each repeat, so
their ratio sees the same machine load. Building the ``IKTargets`` (validation included) is
timed apart: neither IK time contains it.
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

from walker.kinematics import IDENTITY_ROTATION, IKTargets, WholeBodyIK  # noqa: E402
from walker.robot_model import load_robot_model  # noqa: E402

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


def bench_ik(
    ik: WholeBodyIK, targets: list[IKTargets]
) -> tuple[float, float, int, float, list[np.ndarray]]:
    """Median seconds per tick, mean and max iterations, max COM error [m], the solutions."""
    ik.reset()
    ik.solve(targets[0])  # start on the trajectory, as a running controller would
    times, iterations, com_errors, solutions = [], [], [], []
    for target in targets[1:]:
        start = time.perf_counter()
        result = ik.solve_detailed(target)
        times.append(time.perf_counter() - start)
        iterations.append(result.iterations)
        com_errors.append(result.com_error_m)
        solutions.append(result.q)
    return (
        float(np.median(times)),
        float(np.mean(iterations)),
        max(iterations),
        max(com_errors),
        solutions,
    )


def bench_track(
    ik: WholeBodyIK, targets: list[IKTargets], exact: list[np.ndarray]
) -> tuple[float, float, float]:
    """Median seconds per ``track`` tick, its max position residual [m] (COM or a sole, after
    the step) and its max joint distance [rad] from the exact solutions ``exact``."""
    ik.reset()
    ik.solve(targets[0])
    times, residuals, joint_errors = [], [], []
    for target, q_exact in zip(targets[1:], exact, strict=True):
        start = time.perf_counter()
        result = ik.track(target)
        times.append(time.perf_counter() - start)
        residuals.append(max(result.com_error_m, result.foot_error_m))
        joint_errors.append(float(np.abs(result.joint_positions - q_exact[7:]).max()))
    return float(np.median(times)), max(residuals), max(joint_errors)


def bench_targets(targets: list[IKTargets], upright: bool) -> float:
    """Median seconds to build one tick's ``IKTargets`` from its arrays (what a caller of
    ``track`` pays on top, and a caller of ``track_arrays`` does not).

    The trajectory's sole rotations are matrices, each copied and checked for orthonormality;
    ``upright`` passes ``IDENTITY_ROTATION`` instead, taken as it is, as the controller does.
    """
    times = []
    for target in targets:
        left, right = (
            (IDENTITY_ROTATION, IDENTITY_ROTATION)
            if upright
            else (target.left_foot_rotation, target.right_foot_rotation)
        )
        fields = [target.com_world, target.left_foot_position, left,
                  target.right_foot_position, right]  # fmt: skip
        start = time.perf_counter()
        IKTargets(*fields)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench_mj_step() -> float:
    model = mujoco.MjModel.from_xml_path(load_robot_model().path)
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
    ik_runs, track_runs = [], []
    for _ in range(args.repeats):
        ik_runs.append(bench_ik(ik, targets))
        track_runs.append(bench_track(ik, targets, ik_runs[-1][4]))
    targets_runs = [bench_targets(targets, upright=False) for _ in range(args.repeats)]
    upright_runs = [bench_targets(targets, upright=True) for _ in range(args.repeats)]
    mj_runs = [bench_mj_step() for _ in range(args.repeats)]
    ik_tick = float(np.median([run[0] for run in ik_runs]))
    track_tick = float(np.median([run[0] for run in track_runs]))
    ratios = [solve[0] / track[0] for solve, track in zip(ik_runs, track_runs, strict=True)]
    solve_over_track = float(np.median(ratios))  # per repeat: each pair saw the same load
    mj_step = float(np.median(mj_runs))
    results = {
        "control_rate_hz": CONTROL_RATE_HZ,
        "ticks": args.ticks,
        "repeats": args.repeats,
        "ik_solve_per_tick_us": ik_tick * 1e6,
        "ik_mean_iterations": ik_runs[0][1],
        "ik_max_iterations": ik_runs[0][2],
        "ik_max_com_error_m": ik_runs[0][3],
        "track_per_tick_us": track_tick * 1e6,
        "solve_over_track": solve_over_track,
        "track_max_residual_m": track_runs[0][1],
        "track_max_joint_error_rad": track_runs[0][2],
        "targets_build_us": float(np.median(targets_runs)) * 1e6,
        "targets_build_upright_us": float(np.median(upright_runs)) * 1e6,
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
    print(f"{'track per tick (median) [us]':<34}{results['track_per_tick_us']:>12.1f}")
    print(f"{'solve_detailed / track':<34}{results['solve_over_track']:>12.2f}")
    print(f"{'track max residual [m]':<34}{results['track_max_residual_m']:>12.1e}")
    print(f"{'track max joint error [rad]':<34}{results['track_max_joint_error_rad']:>12.1e}")
    print(f"{'IKTargets build (median) [us]':<34}{results['targets_build_us']:>12.1f}")
    print(f"{'  with IDENTITY_ROTATION soles':<34}{results['targets_build_upright_us']:>12.1f}")
    print(f"{'mj_step (median) [us]':<34}{results['mj_step_us']:>12.1f}")
    print(f"{'IK / mj_step':<34}{results['ik_over_mj_step']:>12.2f}")
    print(f"{'IK / 5 mj_steps (one tick)':<34}{results['ik_over_physics_per_tick']:>12.2f}")
    print(f"{'IK share of a 5 ms tick':<34}{results['ik_budget_fraction_at_200hz']:>12.3f}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""A run as a Rerun recording (``walker run ... --rerun FILE.rrd``; needs ``walker[rerun]``).

Everything is logged after the run, from its log (``RunResult.log``) on the ``sim_time``
timeline, but the joint targets, which the log does not hold: ``run_recorded`` steps the walk
one tick at a time (``Walk.step``, the same loop ``run`` runs) and reads the command the robot
was sent after each tick. The walk is the same as without the recording, bit for bit.

Entities (``ENTITY_PATHS``; one sample per tick for every time series):

- ``world/robot/<body>``: each body's world pose, from ``log["qpos"]`` through the model's
  kinematics; under it, ``geom_<i>``: the body's boxes, capsules, cylinders, spheres and
  ellipsoids as static shapes in the body's frame (a mesh as its bounding box);
- ``world/footsteps/planned`` and ``world/footsteps/final``: the soles of the plan before and
  after step adjustment (static), ``world/footsteps/landed``: where each foot landed;
- ``world/pushes``: an arrow at the COM along each push, from its start for its duration (at
  least ``PUSH_ARROW_MIN_S``), cleared after;
- ``world/com``, ``world/dcm``, ``world/zmp``: the measured points on the floor (COM at its
  ground projection) per tick;
- ``signals/<zmp|com|dcm>/<x|y>/<reference|measured>`` (and ``signals/zmp/<x|y>/desired``):
  the reference and measured ZMP, COM and DCM per plane;
- ``signals/step_adjustment/<x|y>``: each adjustment's offset of the landing, at its time;
- ``joints/<joint>/target`` and ``joints/<joint>/measured``: each joint's commanded target and
  its angle [rad] (full body only).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from walker.errors import BackendUnavailableError

__all__ = ["INSTALL", "TIMELINE", "check_rerun", "run_recorded", "write_rrd"]

INSTALL = 'pip install "walker[rerun]"  (or: pip install "rerun-sdk==0.41.*")'
TIMELINE = "sim_time"
PUSH_ARROW_MIN_S = 0.5  # as walker.video: a 10 ms push stays on screen this long [s]
PUSH_ARROW_M_PER_N = 0.004
_PLANES = ("x", "y")


def check_rerun() -> None:
    """Refuse (exit 2) when rerun-sdk is not installed, naming the install command."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise BackendUnavailableError(
            f"--rerun needs the rerun-sdk package, which is not installed: {INSTALL}"
        ) from None


def run_recorded(scenario, backend: str, seed: int | None, path: Path):
    """``walker.runner.run`` with a Rerun recording of it written to ``path``."""
    from walker.runner import Walk

    walk = Walk(scenario, backend, seed)
    robot = getattr(walk.simulator, "robot", None)
    targets: list[np.ndarray] = []
    while not walk.over:
        before = walk.tick
        walk.step()
        if robot is not None and walk.tick > before:
            targets.append(np.array(robot.command.q_des))
    result = walk.finish()
    joints = None if robot is None else (robot.description.joint_names, np.array(targets))
    write_rrd(result, walk.scenario, path, joints)
    return result


def _geom_shapes(rr, model, body: int):
    """(entity name, archetype, local translation, local quaternion xyzw) of the body's geoms."""
    import mujoco

    G = mujoco.mjtGeom
    out = []
    for g in np.flatnonzero(model.geom_bodyid == body):
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        rgba = model.geom_rgba[g]
        color = [int(255 * c) for c in rgba]
        pos, quat = model.geom_pos[g], model.geom_quat[g]  # wxyz
        if model.geom_matid[g] >= 0:
            color = [int(255 * c) for c in model.mat_rgba[model.geom_matid[g]]]
        if kind == G.mjGEOM_BOX:
            shape = rr.Boxes3D(half_sizes=[size], colors=[color])
        elif kind == G.mjGEOM_CAPSULE:  # Rerun's runs from its origin along +z
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                                  translations=[[0, 0, -size[1]]], colors=[color])  # fmt: skip
        elif kind == G.mjGEOM_CYLINDER:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color])
        elif kind == G.mjGEOM_SPHERE:
            shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color])
        elif kind == G.mjGEOM_ELLIPSOID:
            shape = rr.Ellipsoids3D(half_sizes=[size], colors=[color])
        elif kind == G.mjGEOM_MESH:  # its bounding box (geom_aabb: centre, half sizes)
            aabb = model.geom_aabb[g]
            shape = rr.Boxes3D(centers=[aabb[:3]], half_sizes=[aabb[3:]], colors=[color])
        else:
            continue
        out.append((f"geom_{g}", shape, pos, [quat[1], quat[2], quat[3], quat[0]]))
    return out


def write_rrd(result, scenario, path: str | Path, joint_targets=None) -> Path:
    """Write the run's recording to ``path`` (to a temporary name beside it, then renamed);
    ``joint_targets``: (joint names, targets with one row per tick), or None."""
    import rerun as rr

    from walker.atomic import atomic_path

    path = Path(path)
    log = result.log
    times = np.asarray(log["time"], dtype=float)
    rec = rr.RecordingStream("walker", recording_id=f"{scenario.name}-{result.summary['seed']}")
    rec.set_log_time_enabled(False)  # the simulation's timeline only, not the wall clock's
    index = [rr.TimeColumn(TIMELINE, duration=times)]
    with atomic_path(path, suffix=".tmp.rrd") as tmp:
        rec.save(tmp)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _log_footsteps(rr, rec, scenario, log)
        _log_signals(rr, rec, log, index)
        _log_adjustments(rr, rec, log)
        com3 = None
        if "qpos" in log:  # the body poses and shapes, the joints
            com3 = _log_bodies(rr, rec, scenario, log, index)
            if joint_targets is not None:
                _log_joints(rr, rec, scenario, log, joint_targets, index)
        _log_pushes(rr, rec, log, times, com3)
        rec.flush()
        rec.disconnect()
    return path


def _log_footsteps(rr, rec, scenario, log) -> None:
    """The footstep plan, before and after step adjustment (static), and each landing at its
    touch-down time."""
    length, width = scenario.robot.foot_length, scenario.robot.foot_width
    for name, xy_key, yaw_key in (
        ("planned", "footsteps_planned", "footsteps_planned_yaw"),
        ("final", "footsteps_final", "footsteps_final_yaw"),
    ):
        xy = np.asarray(log[xy_key]).reshape(-1, 2)
        yaw = np.asarray(log.get(yaw_key, np.zeros(len(xy))))
        rec.log(
            f"world/footsteps/{name}",
            rr.Boxes3D(
                centers=np.column_stack([xy, np.full(len(xy), 0.001)]),
                half_sizes=[[length / 2, width / 2, 0.001]] * len(xy),
                rotation_axis_angles=[
                    rr.RotationAxisAngle([0, 0, 1], radians=float(a)) for a in yaw
                ],  # fmt: skip
                colors=[[200, 200, 200] if name == "planned" else [165, 50, 230]] * len(xy),
            ),
            static=True,
        )
    landed = np.asarray(log["footsteps_landed"]).reshape(-1, 2)
    for t, xy in zip(np.asarray(log["landing_times"]), landed, strict=True):
        rec.set_time(TIMELINE, duration=float(t))
        rec.log("world/footsteps/landed", rr.Points3D([[xy[0], xy[1], 0.002]], radii=0.01))


def _log_signals(rr, rec, log, index) -> None:
    """The reference and measured ZMP, COM and DCM per plane, and the measured points on the
    floor, one sample per tick."""
    signals = {
        "zmp": (("reference", "zmp_reference"), ("desired", "zmp_desired"),
                ("measured", "zmp_measured")),
        "com": (("reference", "com_reference"), ("measured", "com_true")),
        "dcm": (("reference", "dcm_reference"), ("measured", "dcm_true")),
    }  # fmt: skip
    for quantity, keys in signals.items():
        for label, key in keys:
            values = np.asarray(log[key], dtype=float)
            for i, plane in enumerate(_PLANES):
                rec.send_columns(
                    f"signals/{quantity}/{plane}/{label}", indexes=index,
                    columns=rr.Scalars.columns(scalars=values[:, i]),
                )  # fmt: skip
    n = len(log["time"])
    for quantity, key in (("com", "com_true"), ("dcm", "dcm_true"), ("zmp", "zmp_measured")):
        xy = np.asarray(log[key], dtype=float)
        rec.send_columns(
            f"world/{quantity}", indexes=index,
            columns=rr.Points3D.columns(positions=np.column_stack([xy, np.zeros(n)])),
        )  # fmt: skip


def _log_adjustments(rr, rec, log) -> None:
    """Each step adjustment's landing offset per plane, at its time: (time, step, dx, dy)."""
    for row in np.asarray(log["adjustments"]).reshape(-1, 4):
        rec.set_time(TIMELINE, duration=float(row[0]))
        for i, plane in enumerate(_PLANES):
            rec.log(f"signals/step_adjustment/{plane}", rr.Scalars(float(row[2 + i])))


def _log_pushes(rr, rec, log, times, com3) -> None:
    """The pushes, as arrows ending at the COM (at least PUSH_ARROW_MIN_S on screen)."""
    n = len(times)
    com_at = com3 if com3 is not None else np.column_stack([log["com_true"], np.zeros(n)])
    for t0, duration, *force in np.asarray(log["pushes"]).reshape(-1, 5):
        f = np.asarray(force, dtype=float)
        norm = float(np.linalg.norm(f))
        if norm == 0.0:
            continue
        row = min(int(np.searchsorted(times, t0 - 1e-9)), n - 1)
        length_m = float(np.clip(norm * PUSH_ARROW_M_PER_N, 0.15, 0.8))
        vec = f / norm * length_m
        rec.set_time(TIMELINE, duration=float(t0))
        rec.log("world/pushes", rr.Arrows3D(origins=[com_at[row] - vec], vectors=[vec],
                                            colors=[[255, 128, 0]]))  # fmt: skip
        rec.set_time(TIMELINE, duration=float(t0 + max(duration, PUSH_ARROW_MIN_S)))
        rec.log("world/pushes", rr.Clear(recursive=False))


def _log_bodies(rr, rec, scenario, log, index) -> np.ndarray:
    """Each body's pose per tick (kinematics of ``log["qpos"]``) and its static shapes; returns
    the whole-body COM per tick."""
    import mujoco

    from walker.sim.mujoco_model import compile_robot

    robot = scenario.robot_model
    model = compile_robot(robot, scenario.simulation.dt)
    data = mujoco.MjData(model)
    qpos = np.asarray(log["qpos"], dtype=float)
    base = model.body(robot.base_body).id
    bodies = [b for b in range(1, model.nbody) if model.body_rootid[b] == model.body_rootid[base]]
    pos = np.empty((len(qpos), len(bodies), 3))
    quat = np.empty((len(qpos), len(bodies), 4))
    com = np.empty((len(qpos), 3))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        pos[k] = data.xpos[bodies]
        quat[k] = data.xquat[bodies][:, [1, 2, 3, 0]]  # xyzw
        com[k] = data.subtree_com[base]
    for j, b in enumerate(bodies):
        entity = f"world/robot/{model.body(b).name or f'body_{b}'}"
        rec.send_columns(
            entity, indexes=index,
            columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=quat[:, j]),
        )  # fmt: skip
        for name, shape, p, q in _geom_shapes(rr, model, b):
            rec.log(f"{entity}/{name}", rr.Transform3D(translation=p, quaternion=q), static=True)
            rec.log(f"{entity}/{name}", shape, static=True)
    return com


def _log_joints(rr, rec, scenario, log, targets, index) -> None:
    """Each joint's target (``targets``: the joint names and one row per tick) and angle."""
    from walker.sim.mujoco_model import compile_robot

    names, values_per_tick = targets
    model = compile_robot(scenario.robot_model, scenario.simulation.dt)
    qpos = np.asarray(log["qpos"], dtype=float)
    for i, name in enumerate(names):
        adr = model.jnt_qposadr[model.joint(name).id]
        for label, values in (("target", values_per_tick[:, i]), ("measured", qpos[:, adr])):
            rec.send_columns(
                f"joints/{name}/{label}", indexes=index,
                columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
            )  # fmt: skip

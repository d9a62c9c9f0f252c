"""MuJoCo <-> Pinocchio configuration and velocity conversions: round trips and physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from walker.kinematics import (
    WholeBodyIK,
    qpos_mujoco_to_pinocchio,
    qpos_pinocchio_to_mujoco,
    quaternion_wxyz_to_rotation,
    qvel_mujoco_to_pinocchio,
    qvel_pinocchio_to_mujoco,
)
from walker.model_check import compared_frames
from walker.robot_model import load_robot_model
from walker.sim.mujoco_model import compile_robot

pytestmark = pytest.mark.xdist_group("test_conventions")  # its module fixtures once

EXACT_TOL = 1e-12
FK_TOL = 1e-9
# MuJoCo integrates a free joint on R3 x SO3, Pinocchio on SE3: the two agree to first order only,
# differing by ~dt^2 |w| |v|. A tiny step makes that negligible and isolates the convention.
INTEGRATION_DT_S = 1e-6
INTEGRATION_TOL = 1e-10
N_RANDOM = 20
ROBOT = load_robot_model()  # the bundled default
SITES = compared_frames(ROBOT)  # walker's sole and ankle frames, sites in MuJoCo


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return compile_robot(ROBOT, ROBOT.timestep)


@pytest.fixture(scope="module")
def ik() -> WholeBodyIK:
    return WholeBodyIK()


def _random_states(model: mujoco.MjModel, seed: int = 0):
    rng = np.random.default_rng(seed)
    lower, upper = model.jnt_range[1:].T
    for _ in range(N_RANDOM):
        quat = rng.normal(size=4)
        qpos = np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat)])
        qpos = np.concatenate([qpos, rng.uniform(lower, upper)])
        yield qpos, rng.uniform(-2, 2, model.nv)


def test_qpos_conversion_round_trips_and_moves_only_the_quaternion(mj_model) -> None:
    for qpos, _ in _random_states(mj_model):
        q = qpos_mujoco_to_pinocchio(qpos)
        assert np.array_equal(q[[6, 3, 4, 5]], qpos[3:7])
        assert np.array_equal(q[:3], qpos[:3]) and np.array_equal(q[7:], qpos[7:])
        assert np.array_equal(qpos_pinocchio_to_mujoco(q), qpos)


def test_qvel_conversion_round_trips_and_keeps_angular_velocity(mj_model) -> None:
    for qpos, qvel in _random_states(mj_model):
        v = qvel_mujoco_to_pinocchio(qvel, qpos)
        assert np.array_equal(v[3:], qvel[3:])
        assert np.linalg.norm(v[:3]) == pytest.approx(np.linalg.norm(qvel[:3]))
        back = qvel_pinocchio_to_mujoco(v, qpos_mujoco_to_pinocchio(qpos))
        assert np.allclose(back, qvel, atol=EXACT_TOL)


def test_conversions_do_not_modify_their_inputs(mj_model) -> None:
    qpos, qvel = next(_random_states(mj_model))
    qpos0, qvel0 = qpos.copy(), qvel.copy()
    qpos_mujoco_to_pinocchio(qpos)
    qvel_mujoco_to_pinocchio(qvel, qpos)
    assert np.array_equal(qpos, qpos0) and np.array_equal(qvel, qvel0)


def test_quaternion_to_rotation_matches_mujoco(mj_model) -> None:
    for qpos, _ in _random_states(mj_model):
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, qpos[3:7])
        assert np.allclose(quaternion_wxyz_to_rotation(qpos[3:7]), expected.reshape(3, 3))


def test_mujoco_sites_match_pinocchio_frames_for_converted_configurations(mj_model, ik) -> None:
    data = mujoco.MjData(mj_model)
    for qpos, _ in _random_states(mj_model):
        data.qpos[:] = qpos
        mujoco.mj_forward(mj_model, data)
        q = qpos_mujoco_to_pinocchio(qpos)
        for site in SITES:
            position, rotation = ik.frame_pose(q, site)
            assert np.allclose(position, data.site(site).xpos, atol=FK_TOL)
            assert np.allclose(rotation, data.site(site).xmat.reshape(3, 3), atol=FK_TOL)
        assert np.allclose(ik.center_of_mass(q), data.subtree_com[1], atol=FK_TOL)


def test_converted_velocities_integrate_to_the_same_configuration(mj_model, ik) -> None:
    for qpos, qvel in _random_states(mj_model):
        mj_next = qpos.copy()
        mujoco.mj_integratePos(mj_model, mj_next, qvel, INTEGRATION_DT_S)
        q = qpos_mujoco_to_pinocchio(qpos)
        v = qvel_mujoco_to_pinocchio(qvel, qpos)
        pin_next = pin.integrate(ik.model, q, v * INTEGRATION_DT_S)
        assert np.allclose(
            qpos_pinocchio_to_mujoco(pin_next), mj_next, rtol=0, atol=INTEGRATION_TOL
        )
        # The unconverted velocity must fail, or this test could not detect a convention bug.
        wrong = pin.integrate(ik.model, q, qvel * INTEGRATION_DT_S)
        assert not np.allclose(
            qpos_pinocchio_to_mujoco(wrong), mj_next, rtol=0, atol=INTEGRATION_TOL
        )


def test_converted_velocities_give_the_same_com_velocity(mj_model, ik) -> None:
    data = mujoco.MjData(mj_model)
    pin_data = ik.model.createData()
    for qpos, qvel in _random_states(mj_model):
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(mj_model, data)
        mujoco.mj_subtreeVel(mj_model, data)
        q, v = qpos_mujoco_to_pinocchio(qpos), qvel_mujoco_to_pinocchio(qvel, qpos)
        pin.centerOfMass(ik.model, pin_data, q, v)
        assert np.allclose(pin_data.vcom[0], data.subtree_linvel[1], atol=FK_TOL)


def test_short_vectors_are_rejected_with_the_argument_name() -> None:
    with pytest.raises(ValueError, match="qpos"):
        qpos_mujoco_to_pinocchio(np.zeros(5))

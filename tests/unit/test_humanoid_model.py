"""The generated AMP humanoid MJCF: mass, DoF order, limits, actuators, and PD standing under gravity."""

from __future__ import annotations

import mujoco
import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants, kinematics, mjcf


def test_bodies_mass_and_tree() -> None:
    model = mjcf.humanoid_model()
    names = [model.body(i).name for i in range(1, 16)]
    assert names == list(constants.BODY_NAMES)
    assert abs(float(model.body_mass[1:16].sum()) - 48.9) < 0.1
    parents = [int(model.body_parentid[i]) - 1 for i in range(1, 16)]
    assert parents == [-1 if p == -1 else p for p in [-1, *constants.PARENTS[1:]]]
    np.testing.assert_allclose(model.body_pos[2:16], constants.BODY_OFFSETS[1:], atol=1e-9)


def test_dofs_limits_and_actuators_in_order() -> None:
    model = mjcf.humanoid_model()
    assert (model.nq, model.nv, model.nu) == (35, 34, 28)
    joint_names = [model.joint(i).name for i in range(1, model.njnt)]
    assert joint_names == list(constants.DOF_NAMES) and len(constants.DOF_NAMES) == 28
    np.testing.assert_allclose(model.jnt_range[1:, 0], constants.DOF_LOWER, atol=1e-6)
    np.testing.assert_allclose(model.jnt_range[1:, 1], constants.DOF_UPPER, atol=1e-6)
    for i in range(28):
        assert model.actuator_trnid[i, 0] == i + 1  # actuator i drives joint i+1 = DoF i
        assert model.jnt_dofadr[i + 1] == 6 + i
        np.testing.assert_allclose(
            model.actuator_forcerange[i], [-constants.TORQUE_LIMIT[i], constants.TORQUE_LIMIT[i]]
        )
        assert model.actuator_gainprm[i, 0] == constants.KP[i]
        assert model.actuator_biasprm[i, 1:3].tolist() == [-constants.KP[i], -constants.KD[i]]
    assert np.all(model.jnt_stiffness == 0) and np.all(model.dof_damping == 0)
    np.testing.assert_allclose(model.dof_armature[6:], constants.ARMATURE)


def test_action_offset_scale_as_ase() -> None:
    s = constants.ACTION_SCALE
    np.testing.assert_allclose(s[constants.JOINTS[0].dofs], 1.885, atol=1e-3)  # abdomen
    np.testing.assert_allclose(s[constants.DOF_INDEX["right_shoulder_y"]], np.pi)
    np.testing.assert_allclose(s[constants.DOF_INDEX["left_hip_x"]], 2.932, atol=1e-3)
    np.testing.assert_allclose(constants.ACTION_OFFSET[constants.DOF_INDEX["right_elbow"]], -1.396, atol=1e-3)
    np.testing.assert_allclose(constants.ACTION_OFFSET[constants.DOF_INDEX["left_knee"]], 1.396, atol=1e-3)
    np.testing.assert_allclose(s[constants.DOF_INDEX["left_knee"]], 1.955, atol=1e-3)
    target = constants.ACTION_OFFSET + constants.ACTION_SCALE * constants.standing_action()
    np.testing.assert_allclose(target, 0.0, atol=1e-12)
    assert constants.KEY_BODY_IDS == (5, 8, 11, 14)


def test_pd_holds_standing_pose_for_five_seconds() -> None:
    """Tolerance: root height within 3 cm of 0.89 m and every DoF within 0.05 rad of 0 after 5 s."""
    model = mjcf.humanoid_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    action = constants.standing_action()
    data.ctrl[:] = constants.ACTION_OFFSET + constants.ACTION_SCALE * action
    heights = []
    for _ in range(5 * 30):
        mujoco.mj_step(model, data, nstep=4)
        heights.append(data.qpos[2])
    assert abs(data.qpos[2] - constants.ROOT_HEIGHT) < 0.03
    assert np.max(np.abs(data.qpos[constants.DOF_QPOS])) < 0.05
    assert np.std(heights[-30:]) < 1e-3  # settled, not oscillating
    assert np.all(np.isfinite(data.qvel)) and np.max(np.abs(data.qvel)) < 0.05


def test_pd_tracks_a_bent_pose() -> None:
    """Lifting the right arm forward: the shoulder reaches the PD target (gravity sag < 0.1 rad)."""
    model = mjcf.humanoid_model()
    data = mujoco.MjData(model)
    target = np.zeros(28)
    target[constants.DOF_INDEX["right_shoulder_y"]] = -1.2
    target[constants.DOF_INDEX["right_elbow"]] = -1.0
    data.ctrl[:] = target
    mujoco.mj_step(model, data, nstep=240)
    assert abs(data.qpos[7 + constants.DOF_INDEX["right_shoulder_y"]] + 1.2) < 0.1
    assert abs(data.qpos[7 + constants.DOF_INDEX["right_elbow"]] + 1.0) < 0.1


def test_forward_kinematics_matches_simulation(rng: np.random.Generator) -> None:
    model = mjcf.humanoid_model()
    data = mujoco.MjData(model)
    n = 5
    root_pos = rng.normal(size=(n, 3))
    root_quat = geo.quat_normalize(rng.normal(size=(n, 4)))
    dof = rng.uniform(constants.DOF_LOWER, constants.DOF_UPPER, size=(n, 28))
    pos, quat = kinematics.forward_kinematics(root_pos, root_quat, dof)
    assert pos.shape == (n, 15, 3) and quat.shape == (n, 15, 4)
    for i in range(n):
        data.qpos[:] = np.concatenate([root_pos[i], root_quat[i], dof[i]])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(pos[i], data.xpos[1:16], atol=1e-9)
    np.testing.assert_allclose(pos[:, 0], root_pos, atol=1e-12)
    # the torso's local rotation is the abdomen Euler xyz
    local = geo.quat_mul(geo.quat_conj(quat[:, 0]), quat[:, 1])
    np.testing.assert_allclose(np.abs(np.sum(local * geo.euler_xyz_to_quat(dof[:, 0:3]), -1)), 1.0, atol=1e-9)


def test_finite_difference_velocities() -> None:
    fps = 30.0
    t = np.arange(40) / fps
    dof = np.stack([np.sin(t)] * 28, axis=1)
    vel = kinematics.dof_velocities(dof, fps)
    np.testing.assert_allclose(vel[1:-1, 0], np.cos(t[1:-1]), atol=2e-3)
    pos = np.stack([2.0 * t, -t, 0.9 + 0 * t], axis=1)
    np.testing.assert_allclose(kinematics.root_linear_velocity(pos, fps), [[2.0, -1.0, 0.0]] * 40, atol=1e-9)
    quat = geo.yaw_quat(1.5 * t)  # spinning about z at 1.5 rad/s
    ang = kinematics.root_angular_velocity(quat, fps)
    np.testing.assert_allclose(ang, [[0.0, 0.0, 1.5]] * 40, atol=1e-9)

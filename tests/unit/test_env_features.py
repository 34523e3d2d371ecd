"""The 114-D state features and goal features on posed humanoid configurations, checked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from physhsi import features
from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.humanoid.kinematics import forward_kinematics


def _posed(yaw: float, root: tuple[float, float, float], dof: np.ndarray | None = None) -> dict:
    q = geo.yaw_quat(np.array([yaw]))
    rp = np.array([root])
    dof = np.zeros((1, 28)) if dof is None else dof[None]
    pos, _ = forward_kinematics(rp, q, dof)
    return {"root_pos": rp, "root_quat": q, "dof_pos": dof, "key_pos": pos[:, list(constants.KEY_BODY_IDS)]}


def _state(p: dict, lin=(0, 0, 0), ang=(0, 0, 0), obj_pos=None, obj_quat=None, dof_vel=None) -> np.ndarray:
    return features.state_features(
        p["root_pos"],
        p["root_quat"],
        np.array([lin], float),
        np.array([ang], float),
        p["dof_pos"],
        np.zeros((1, 28)) if dof_vel is None else dof_vel[None],
        p["key_pos"],
        p["root_pos"] if obj_pos is None else np.array([obj_pos], float),
        geo.quat_identity((1,)) if obj_quat is None else obj_quat,
    )


def test_slices_cover_114_dims() -> None:
    slices = [
        features.ROOT_HEIGHT,
        features.ROOT_ROT,
        features.ROOT_LINVEL,
        features.ROOT_ANGVEL,
        features.JOINT_ROT,
        features.DOF_VEL,
        features.KEY_POS,
        features.OBJ_POS,
        features.OBJ_ROT,
    ]
    covered = np.concatenate([np.arange(114)[s] for s in slices])
    assert covered.tolist() == list(range(114))
    assert features.JOINT_ROT.stop - features.JOINT_ROT.start == 8 * 6 + 4


def test_yaw_90_velocities_are_in_heading_frame() -> None:
    p = _posed(np.pi / 2, (1.0, 2.0, 0.89))
    s = _state(p, lin=(0.0, 1.5, 0.2), ang=(0.0, 0.0, 2.0))[0]
    assert s.shape == (114,) and s.dtype == np.float32
    assert s[features.ROOT_HEIGHT][0] == pytest.approx(0.89)
    # moving along world +y while facing +y = moving forward in the heading frame
    np.testing.assert_allclose(s[features.ROOT_LINVEL], [1.5, 0.0, 0.2], atol=1e-6)
    np.testing.assert_allclose(s[features.ROOT_ANGVEL], [0.0, 0.0, 2.0], atol=1e-6)
    # root rotation is heading-local (localRootObs): an upright root at any yaw reads as identity
    np.testing.assert_allclose(s[features.ROOT_ROT], [1, 0, 0, 0, 0, 1], atol=1e-6)


def test_key_bodies_relative_to_root_in_heading_frame() -> None:
    a = _state(_posed(0.0, (0.0, 0.0, 0.89)))[0]
    b = _state(_posed(2.3, (4.0, -1.0, 0.89)))[0]
    np.testing.assert_allclose(
        a[features.KEY_POS], b[features.KEY_POS], atol=1e-6
    )  # invariant to yaw and translation
    # default pose, right hand: shoulder offset + elbow + hand offsets straight down
    off = constants.BODY_OFFSETS
    right_hand = off[1] + off[3] + off[4] + off[5]
    np.testing.assert_allclose(a[features.KEY_POS][0:3], right_hand, atol=1e-6)
    left_foot = off[12] + off[13] + off[14]
    np.testing.assert_allclose(a[features.KEY_POS][9:12], left_foot, atol=1e-6)


def test_joint_rotation_encoding() -> None:
    dof = np.zeros(28)
    dof[constants.DOF_INDEX["right_knee"]] = 0.7
    dof[constants.JOINTS[0].dofs] = [0.2, -0.3, 0.4]
    s = _state(_posed(0.0, (0, 0, 0.89), dof), dof_vel=np.arange(28.0))[0]
    jr = s[features.JOINT_ROT]
    m = geo.quat_to_matrix(geo.euler_xyz_to_quat(np.array([0.2, -0.3, 0.4])))
    np.testing.assert_allclose(jr[0:6], np.concatenate([m[:, 0], m[:, 2]]), atol=1e-6)
    np.testing.assert_allclose(jr[6:12], [1, 0, 0, 0, 0, 1], atol=1e-6)  # neck at zero
    # order: abdomen, neck, r_shoulder (6 each), r_elbow (1), l_shoulder, l_elbow, r_hip, r_knee ...
    knee_at = 6 * 3 + 1 + 6 + 1 + 6
    assert jr[knee_at] == pytest.approx(0.7)
    np.testing.assert_allclose(s[features.DOF_VEL], np.arange(28.0))


def test_object_pose_in_heading_frame() -> None:
    yaw = 0.8
    p = _posed(yaw, (1.0, 1.0, 0.9))
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    obj_q = geo.yaw_quat(np.array([yaw + np.pi / 2]))
    s = _state(p, obj_pos=p["root_pos"][0] + 2.0 * fwd + [0, 0, -0.5], obj_quat=obj_q)[0]
    np.testing.assert_allclose(s[features.OBJ_POS], [2.0, 0.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(
        s[features.OBJ_ROT], [0, 1, 0, 0, 0, 1], atol=1e-6
    )  # object turned +90 deg relative


def test_amp_observation_stacks_oldest_first() -> None:
    hist = np.arange(3 * 2 * 114, dtype=np.float32).reshape(3, 2, 114)
    amp = features.amp_observation(hist)
    assert amp.shape == (2, 342)
    np.testing.assert_array_equal(amp[1, :114], hist[0, 1])
    np.testing.assert_array_equal(amp[1, 228:], hist[2, 1])
    with pytest.raises(DataError, match="history"):
        features.amp_observation(np.zeros((2, 3, 100)))


def test_goal_features_and_corners() -> None:
    p = _posed(np.pi / 2, (0.0, 0.0, 0.9))
    lo, hi = np.array([[-0.5, -0.2, 0.0]]), np.array([[0.5, 0.2, 0.4]])
    corners = features.box_corners(np.array([[0.0, 3.0, 0.0]]), geo.quat_identity((1,)), lo, hi)
    assert corners.shape == (1, 8, 3)
    np.testing.assert_allclose(corners[0, 7], [0.5, 3.2, 0.4])
    g = features.goal_features(p["root_pos"], p["root_quat"], np.array([[[0.0, 3.0, 0.5]]]), corners)
    assert g.shape == (1, features.GOAL_DIMS["sit"])
    np.testing.assert_allclose(g[0, features.SIT_TARGET], [3.0, 0.0, -0.4], atol=1e-6)  # 3 m straight ahead
    c = features.goal_features(
        p["root_pos"],
        p["root_quat"],
        np.array([[[1.0, 0, 0.15]]]),
        corners,
        (np.array([[0.0, 1.0, 0.0]]), np.zeros((1, 3))),
    )
    assert c.shape == (1, features.GOAL_DIMS["carry"])
    np.testing.assert_allclose(c[0, features.CARRY_BOX_LINVEL], [1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(c[0, features.CARRY_TARGET], [0.0, -1.0, -0.75], atol=1e-6)


def test_bad_shapes_name_the_field() -> None:
    p = _posed(0.0, (0, 0, 0.9))
    with pytest.raises(DataError, match="dof_vel"):
        features.state_features(
            p["root_pos"],
            p["root_quat"],
            np.zeros((1, 3)),
            np.zeros((1, 3)),
            p["dof_pos"],
            np.zeros((1, 27)),
            p["key_pos"],
            np.zeros((1, 3)),
            geo.quat_identity((1,)),
        )


def test_closed_form_joint_encoding_matches_quaternions(rng: np.random.Generator) -> None:
    dof = rng.uniform(constants.DOF_LOWER, constants.DOF_UPPER, size=(10, 28))
    enc = features.joint_rotation_features(dof)
    col = 0
    for j in constants.JOINTS:
        if j.kind == "sphere":
            ref = geo.tan_norm(geo.euler_xyz_to_quat(dof[:, j.dofs]))
            np.testing.assert_allclose(enc[:, col : col + 6], ref, atol=1e-12)
            col += 6
        else:
            np.testing.assert_allclose(enc[:, col], dof[:, j.dofs.start])
            col += 1
    assert col == 52


def test_root_rotation_is_yaw_invariant_but_keeps_tilt() -> None:
    pitch = np.array([[np.cos(0.2), 0.0, np.sin(0.2), 0.0]])  # 0.4 rad about the body y axis
    states = []
    for yaw in (0.0, 2.0, -2.5):
        p = _posed(0.0, (0.0, 0.0, 0.89))
        p["root_quat"] = geo.quat_mul(geo.yaw_quat(np.array([yaw])), pitch)
        states.append(_state(p)[0])
    for s in states[1:]:
        np.testing.assert_allclose(s[features.ROOT_ROT], states[0][features.ROOT_ROT], atol=1e-5)
    assert abs(states[0][features.ROOT_ROT][2]) > 0.3  # the forward axis tilts down: tilt is still observed

"""Numpy kinematics and IK of the motion package against the MuJoCo reference FK."""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.humanoid.kinematics import forward_kinematics
from physhsi.motion import ik, skeleton


def _random_pose(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dof = rng.uniform(constants.DOF_LOWER, constants.DOF_UPPER, size=(n, constants.NUM_DOFS))
    return rng.normal(size=(n, 3)), geo.quat_normalize(rng.normal(size=(n, 4))), dof


def test_numpy_fk_matches_mujoco(rng: np.random.Generator) -> None:
    pos, quat, dof = _random_pose(rng, 32)
    bp, bq = forward_kinematics(pos, quat, dof)
    np_pos, np_quat = skeleton.fk(pos, quat, dof)
    np.testing.assert_allclose(np_pos, bp, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(np_quat * bq, axis=-1)), 1.0, atol=1e-9)


def test_dofs_round_trip_through_local_rotations(rng: np.random.Generator) -> None:
    _, _, dof = _random_pose(rng, 200)
    back = skeleton.local_quats_to_dofs(skeleton.dofs_to_local_quats(dof))
    # same rotations (angles may take the other Euler branch only if it is also inside the limits)
    np.testing.assert_allclose(
        np.abs(np.sum(skeleton.dofs_to_local_quats(back) * skeleton.dofs_to_local_quats(dof), -1)),
        1.0,
        atol=1e-6,
    )
    assert np.all(back >= constants.DOF_LOWER - 1e-9) and np.all(back <= constants.DOF_UPPER + 1e-9)


def test_leg_and_arm_ik_reach_targets(rng: np.random.Generator) -> None:
    n = 64
    root = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(0.6, 0.85, n)])
    quat = geo.yaw_quat(rng.uniform(-np.pi, np.pi, n))
    fwd = geo.quat_rotate(quat, np.array([1.0, 0.0, 0.0]))
    lat = geo.quat_rotate(quat, np.array([0.0, 1.0, 0.0]))
    foot = root + 0.15 * fwd * rng.uniform(-1, 1, (n, 1)) - 0.1 * lat
    foot[:, 2] = 0.05
    dof = np.zeros((n, constants.NUM_DOFS))
    ik.solve_leg(dof, root, quat, "right", foot, quat)
    hand = root + 0.3 * fwd + 0.2 * lat + np.array([0.0, 0.0, 0.25])
    ik.solve_arm(dof, root, quat, "left", hand)
    bp, bq = forward_kinematics(root, quat, dof)
    np.testing.assert_allclose(bp[:, constants.BODY_INDEX["right_foot"]], foot, atol=2e-3)
    np.testing.assert_allclose(bp[:, constants.BODY_INDEX["left_hand"]], hand, atol=2e-3)
    # foot stays flat with the commanded yaw
    np.testing.assert_allclose(
        np.abs(np.sum(bq[:, constants.BODY_INDEX["right_foot"]] * quat, -1)), 1.0, atol=1e-3
    )


def test_lowest_point_of_standing_pose_is_the_foot_sole() -> None:
    bp, bq = skeleton.fk(
        np.array([[0.0, 0.0, 1.0]]), geo.quat_identity((1,)), np.zeros((1, constants.NUM_DOFS))
    )
    low = skeleton.geom_lowest_z(bp, bq)[0]
    foot = skeleton.GEOM_NAMES.index("right_foot")
    assert np.argmin(low) in (foot, skeleton.GEOM_NAMES.index("left_foot"))
    # pelvis origin 1.0 - thigh .4215 - shin .4099 - foot box .05
    assert low[foot] == np.float64(low.min())
    np.testing.assert_allclose(low[foot], 1.0 - 0.421546 - 0.40987 - 0.05, atol=1e-9)

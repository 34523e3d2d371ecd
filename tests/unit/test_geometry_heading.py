"""The closed-form rotation helpers equal their quaternion definitions (they replaced them in the hot path)."""

from __future__ import annotations

import numpy as np

from physhsi import features
from physhsi import geometry as geo


def _quats(n: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_tan_norm_is_the_rotated_x_and_z_axes() -> None:
    q = _quats(500, 0)
    ref = np.concatenate(
        [geo.quat_rotate(q, np.array([1.0, 0, 0])), geo.quat_rotate(q, np.array([0, 0, 1.0]))], -1
    )
    np.testing.assert_allclose(geo.tan_norm(q), ref, atol=1e-12)


def test_heading_rotation_equals_the_inverse_heading_quaternion() -> None:
    q = _quats(500, 1)
    v = np.random.default_rng(2).normal(size=(500, 3))
    c, s = geo.heading_cos_sin(q)
    np.testing.assert_allclose(np.arctan2(s, c), geo.heading_angle(q), atol=1e-12)
    ref = geo.quat_rotate(geo.heading_quat_inv(q), v)
    np.testing.assert_allclose(geo.rotate_into_heading(c, s, v), ref, atol=1e-12)
    # the root's own rotation seen from its heading frame, as the features use it
    rel = geo.tan_norm(geo.quat_mul(geo.heading_quat_inv(q), q))
    n = len(q)
    zeros3, zeros28 = np.zeros((n, 3)), np.zeros((n, 28))
    state = features.state_features(
        zeros3, q, zeros3, zeros3, zeros28, zeros28, np.zeros((n, 4, 3)), zeros3, q
    )
    np.testing.assert_allclose(state[:, features.ROOT_ROT], rel, atol=1e-6)  # float32 features
    np.testing.assert_allclose(state[:, features.OBJ_ROT], rel, atol=1e-6)


def test_a_vertical_x_axis_has_heading_zero() -> None:
    q = geo.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(-np.pi / 2))  # x axis -> +z
    c, s = geo.heading_cos_sin(q[None])
    assert (c[0], s[0]) == (1.0, 0.0) and geo.heading_angle(q[None])[0] == 0.0

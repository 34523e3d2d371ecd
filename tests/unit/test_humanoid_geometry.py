"""physhsi.geometry against scipy.spatial.transform.Rotation (which is xyzw; we are wxyz)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from physhsi import geometry as geo


def _rand_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    return geo.quat_normalize(rng.normal(size=(n, 4)))


def _to_scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def _from_scipy(r: Rotation) -> np.ndarray:
    return r.as_quat()[..., [3, 0, 1, 2]]


def _same_rotation(a: np.ndarray, b: np.ndarray) -> None:
    # q and -q are the same rotation
    dots = np.abs(np.sum(a * b, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_mul_conj_rotate_match_scipy(rng: np.random.Generator) -> None:
    a, b = _rand_quats(rng, 50), _rand_quats(rng, 50)
    v = rng.normal(size=(50, 3))
    _same_rotation(geo.quat_mul(a, b), _from_scipy(_to_scipy(a) * _to_scipy(b)))
    np.testing.assert_allclose(geo.quat_rotate(a, v), _to_scipy(a).apply(v), atol=1e-12)
    np.testing.assert_allclose(geo.quat_rotate_inv(a, geo.quat_rotate(a, v)), v, atol=1e-12)
    _same_rotation(geo.quat_conj(a), _from_scipy(_to_scipy(a).inv()))


def test_exp_map_and_matrix_round_trip(rng: np.random.Generator) -> None:
    q = _rand_quats(rng, 64)
    e = geo.quat_to_exp_map(q)
    np.testing.assert_allclose(e, _to_scipy(q).as_rotvec(), atol=1e-9)
    _same_rotation(geo.exp_map_to_quat(e), q)
    np.testing.assert_allclose(geo.quat_to_matrix(q), _to_scipy(q).as_matrix(), atol=1e-12)
    _same_rotation(geo.matrix_to_quat(_to_scipy(q).as_matrix()), q)
    # zero rotation stays finite
    np.testing.assert_allclose(geo.exp_map_to_quat(np.zeros(3)), [1, 0, 0, 0])
    np.testing.assert_allclose(geo.quat_to_exp_map(np.array([1.0, 0, 0, 0])), 0.0)


def test_euler_xyz_is_intrinsic_rx_ry_rz(rng: np.random.Generator) -> None:
    ang = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(64, 3))
    q = geo.euler_xyz_to_quat(ang)
    _same_rotation(q, _from_scipy(Rotation.from_euler("XYZ", ang)))
    m = geo.quat_to_matrix(q)
    rx = Rotation.from_euler("x", ang[:, :1]).as_matrix()
    ry = Rotation.from_euler("y", ang[:, 1:2]).as_matrix()
    rz = Rotation.from_euler("z", ang[:, 2:3]).as_matrix()
    np.testing.assert_allclose(m, rx @ ry @ rz, atol=1e-12)
    np.testing.assert_allclose(geo.quat_to_euler_xyz(q), ang, atol=1e-9)


def test_heading_removes_only_yaw(rng: np.random.Generator) -> None:
    q = _rand_quats(rng, 32)
    yaw = geo.heading_angle(q)
    x = _to_scipy(q).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(yaw, np.arctan2(x[:, 1], x[:, 0]), atol=1e-12)
    local = geo.quat_mul(geo.heading_quat_inv(q), q)
    # after removing heading, the x axis has no y component and points forward
    xl = geo.quat_rotate(local, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(xl[:, 1], 0.0, atol=1e-9)
    assert np.all(xl[:, 0] >= -1e-9)
    _same_rotation(geo.quat_mul(geo.heading_quat(q), local), q)
    np.testing.assert_allclose(geo.heading_angle(geo.yaw_quat(np.array([0.3, -2.0]))), [0.3, -2.0])


def test_tan_norm_columns_of_matrix(rng: np.random.Generator) -> None:
    q = _rand_quats(rng, 16)
    m = _to_scipy(q).as_matrix()
    np.testing.assert_allclose(geo.tan_norm(q), np.concatenate([m[:, :, 0], m[:, :, 2]], -1), atol=1e-12)


@pytest.mark.parametrize("t", [0.0, 0.25, 0.7, 1.0])
def test_slerp_matches_scipy(rng: np.random.Generator, t: float) -> None:
    q0, q1 = _rand_quats(rng, 8), _rand_quats(rng, 8)
    for a, b in zip(q0, q1, strict=True):
        b = b if np.dot(a, b) >= 0 else -b  # scipy slerps the shortest arc of the given pair too
        ref = Slerp([0.0, 1.0], _to_scipy(np.stack([a, b])))([t])
        _same_rotation(geo.slerp(a, b, t), _from_scipy(ref)[0])
    # batched t
    out = geo.slerp(q0, q1, np.full(8, t))
    assert out.shape == (8, 4)

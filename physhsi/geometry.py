"""Batched rotation math in numpy. Quaternions are wxyz (MuJoCo order), unit length, z is up.

Every function accepts arrays with any number of leading batch axes (`[..., 4]` quaternions, `[..., 3]`
vectors, `[..., 3, 3]` matrices) and broadcasts them against each other. Euler angles are intrinsic x-y-z,
i.e. the rotation `Rx(a) @ Ry(b) @ Rz(c)`, which is how three MuJoCo hinges x, y, z on one body compose.
The "heading" of a rotation is the yaw of its rotated x axis projected onto the ground plane.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-9


def _arr(x: np.ndarray | list | tuple | float) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Returns `q` [..., 4] scaled to unit length (identity where the norm is ~0)."""
    q = _arr(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    ident = np.zeros_like(q)
    ident[..., 0] = 1.0
    return np.where(n > _EPS, q / np.maximum(n, _EPS), ident)


def quat_identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Returns identity quaternions of shape [*shape, 4]."""
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Returns the Hamilton product a ⊗ b [..., 4] (apply b first, then a)."""
    a, b = _arr(a), _arr(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross normalizes axes on every call; this plain version is several times faster on small batches.
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Returns the conjugate (= inverse for unit quaternions) of `q` [..., 4]."""
    q = _arr(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Returns `v` [..., 3] rotated by unit quaternion `q` [..., 4] (v' = q v q*)."""
    q, v = _arr(q), _arr(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def quat_rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Returns `v` [..., 3] rotated by the inverse of `q` [..., 4] (world -> frame of q)."""
    return quat_rotate(quat_conj(q), v)


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Returns quaternions [..., 4] rotating by `angle` [...] rad about unit `axis` [..., 3]."""
    axis, angle = _arr(axis), _arr(angle)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def exp_map_to_quat(e: np.ndarray) -> np.ndarray:
    """Returns quaternions [..., 4] from exponential maps (axis * angle, rad) [..., 3]."""
    e = _arr(e)
    angle = np.linalg.norm(e, axis=-1)
    safe = np.where(angle > _EPS, angle, 1.0)
    axis = np.where((angle > _EPS)[..., None], e / safe[..., None], np.array([1.0, 0.0, 0.0]))
    return quat_from_axis_angle(axis, angle)


def quat_to_exp_map(q: np.ndarray) -> np.ndarray:
    """Returns exponential maps [..., 3] (axis * angle, angle in [0, pi]) of quaternions [..., 4]."""
    q = quat_normalize(q)
    q = np.where(q[..., :1] < 0.0, -q, q)  # shortest arc: w >= 0
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    # angle/sin(angle/2) -> 2 as s -> 0; use the series limit to stay finite.
    factor = np.where(s > _EPS, angle / np.where(s > _EPS, s, 1.0), 2.0)
    return q[..., 1:] * factor[..., None]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Returns rotation matrices [..., 3, 3] of unit quaternions [..., 4] (columns = rotated axes)."""
    w, x, y, z = np.moveaxis(quat_normalize(q), -1, 0)
    m = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return m.reshape(*m.shape[:-1], 3, 3)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Returns unit quaternions [..., 4] (w >= 0) of rotation matrices [..., 3, 3]."""
    m = _arr(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Shepperd's method: pick the largest of 4 candidate divisors for numerical stability.
    cands = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1
    )
    k = np.argmax(cands, axis=-1)
    r = 0.5 * np.sqrt(np.maximum(np.take_along_axis(cands, k[..., None], -1)[..., 0], _EPS))
    f = 0.25 / r
    q = np.empty((*m.shape[:-2], 4))
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    options = [
        np.stack([r, d21 * f, d02 * f, d10 * f], -1),
        np.stack([d21 * f, r, s10 * f, s02 * f], -1),
        np.stack([d02 * f, s10 * f, r, s21 * f], -1),
        np.stack([d10 * f, s02 * f, s21 * f, r], -1),
    ]
    for i, opt in enumerate(options):
        q = np.where((k == i)[..., None], opt, q)
    return quat_normalize(np.where(q[..., :1] < 0.0, -q, q))


def euler_xyz_to_quat(angles: np.ndarray) -> np.ndarray:
    """Returns quaternions [..., 4] of intrinsic x-y-z Euler angles [..., 3] (rad): Rx(a) Ry(b) Rz(c)."""
    angles = _arr(angles)
    ex, ey, ez = np.eye(3)
    qx = quat_from_axis_angle(ex, angles[..., 0])
    qy = quat_from_axis_angle(ey, angles[..., 1])
    qz = quat_from_axis_angle(ez, angles[..., 2])
    return quat_mul(quat_mul(qx, qy), qz)


def quat_to_euler_xyz(q: np.ndarray) -> np.ndarray:
    """Returns intrinsic x-y-z Euler angles [..., 3] (rad, b in [-pi/2, pi/2]) of quaternions [..., 4]."""
    m = quat_to_matrix(q)
    # For R = Rx(a) Ry(b) Rz(c): R02 = sin b, R12 = -sin a cos b, R22 = cos a cos b, R01 = -cos b sin c.
    b = np.arcsin(np.clip(m[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-m[..., 1, 2], m[..., 2, 2])
    c = np.arctan2(-m[..., 0, 1], m[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def heading_angle(q: np.ndarray) -> np.ndarray:
    """Returns the yaw [...] (rad, about world z) of the x axis of rotations `q` [..., 4]."""
    x = quat_rotate(q, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(x[..., 1], x[..., 0])


def heading_quat(q: np.ndarray) -> np.ndarray:
    """Returns the yaw-only quaternion [..., 4] of `q` [..., 4] (its heading frame in world)."""
    yaw = heading_angle(q)
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)


def heading_quat_inv(q: np.ndarray) -> np.ndarray:
    """Returns the inverse yaw-only quaternion [..., 4]: rotates world vectors into the heading frame."""
    return quat_conj(heading_quat(q))


def tan_norm(q: np.ndarray) -> np.ndarray:
    """Returns the 6-D tangent-normal encoding [..., 6] = rotate(q, x) ‖ rotate(q, z) of `q` [..., 4]."""
    q = _arr(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 6))
    # Closed form of the rotation matrix's first and third columns: ~4x cheaper than two quat_rotate calls.
    out[..., 0] = 1.0 - 2.0 * (y * y + z * z)
    out[..., 1] = 2.0 * (x * y + w * z)
    out[..., 2] = 2.0 * (x * z - w * y)
    out[..., 3] = 2.0 * (x * z + w * y)
    out[..., 4] = 2.0 * (y * z - w * x)
    out[..., 5] = 1.0 - 2.0 * (x * x + y * y)
    return out


def heading_cos_sin(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns (cos, sin) [...] of the heading (`heading_angle`) of rotations `q` [..., 4], without trig;
    (1, 0) where the x axis is vertical (as atan2(0, 0) = 0)."""
    q = _arr(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    hx, hy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
    n = np.sqrt(hx * hx + hy * hy)
    flat = n > _EPS
    safe = np.where(flat, n, 1.0)
    return np.where(flat, hx / safe, 1.0), np.where(flat, hy / safe, 0.0)


def rotate_into_heading(cos: np.ndarray, sin: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Returns world vectors `v` [..., 3] in the heading frame given by (cos, sin) [...] of its yaw (the
    same as quat_rotate(heading_quat_inv(q), v), as one 2-D rotation)."""
    v = _arr(v)
    out = np.empty(np.broadcast_shapes(v.shape, (*np.shape(cos), 3)))
    out[..., 0] = cos * v[..., 0] + sin * v[..., 1]
    out[..., 1] = cos * v[..., 1] - sin * v[..., 0]
    out[..., 2] = v[..., 2]
    return out


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """Returns quaternions [..., 4] of rotations by `yaw` [...] rad about world z."""
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), _arr(yaw))


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Returns the spherical interpolation [..., 4] from q0 (t=0) to q1 (t=1) along the shortest arc."""
    q0, q1 = quat_normalize(q0), quat_normalize(q1)
    t = _arr(t)
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    t = t[..., None] if t.ndim > 0 else t
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-6  # nearly parallel: linear interpolation is exact to first order
    safe = np.where(near, 1.0, sin_t)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)

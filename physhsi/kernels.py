"""Compiled row kernels of the env hot path (numba): the ONE implementation of the state and goal features,
the box geometry and the batch I/O between MuJoCo and `RawBatch`.

Why compiled: the numpy versions cost ~1.5 us per numpy call whatever the batch size, and a vector step made
about 300 of them, so at 16 envs features and rewards took a third of the physics time (issue 13). Here each
quantity is a loop over rows of plain float arithmetic; the public functions in `features`, `rewards` and
`batch` validate their inputs and call these. Compiled once per machine (`cache=True`, in `__pycache__`, or
`NUMBA_CACHE_DIR`); `nogil` so physics threads are not blocked.

Frames and units as in `physhsi.features`: world frame in, heading frame out, m, rad, s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba.extending import overload

from physhsi.humanoid import constants

jit: Any = numba.njit(cache=True, nogil=True, error_model="numpy")


def row_at(arrays: tuple[np.ndarray, ...], i: int) -> tuple[Any, ...]:
    """Returns (a[i] for a in arrays): row i of every batched input, for compiled code only (below).

    The batched kernels loop over rows and hand each row to the per-row function the fused step also
    calls, so each batched kernel is `for i: row_fn(*row_at(arrays, i))` instead of its own copy of the
    row function's parameter list. Numba cannot build a tuple of mixed types in a loop, so the overload
    below unrolls it at compile time, one element per recursion."""
    raise NotImplementedError("row_at runs inside numba-compiled code only")


@overload(row_at)
def _row_at(arrays: Any, i: Any) -> Any:
    def last(arrays: Any, i: Any) -> Any:
        return (arrays[0][i],)

    def impl(arrays: Any, i: Any) -> Any:
        return (arrays[0][i], *row_at(arrays[1:], i))

    return last if len(arrays) == 1 else impl


def map_rows(row: Callable[..., float]) -> Callable[..., None]:
    """Returns the compiled batched form of the row function `row`: `rows(out [N], scalars, *arrays)` sets
    out[i] = row(*(a[i] for a in arrays), *scalars) for arrays [N, ...] in `row`'s parameter order and
    its trailing scalar arguments `scalars` (a tuple).

    Not cached on disk (numba cannot cache a function closing over another compiled function): each
    process compiles it on its first call (a fraction of a second, `row` itself comes from the cache).
    Only the public batched functions use these; the vector env's step is one fused cached kernel."""

    @numba.njit(nogil=True, error_model="numpy")
    def rows(out: np.ndarray, scalars: tuple[float, ...], *arrays: np.ndarray) -> None:
        for i in range(out.shape[0]):
            out[i] = row(*row_at(arrays, i), *scalars)

    return rows


_EPS = 1e-9  # as physhsi.geometry: (cos, sin) = (1, 0) for a vertical x axis
_SPHERE_DOFS = np.array(
    [constants.JOINTS[j].dofs.start for j in constants.SPHERE_JOINTS], np.int64
)  # [8] first DoF
_HINGE_DOFS = np.array([constants.JOINTS[j].dofs.start for j in constants.HINGE_JOINTS], np.int64)  # [4]
_JOINT_COLS = np.cumsum([0] + [6 if j.kind == "sphere" else 1 for j in constants.JOINTS])[:-1]
_SPHERE_COLS = np.array(
    _JOINT_COLS[list(constants.SPHERE_JOINTS)], np.int64
)  # [8] first column in the 52-D block
_HINGE_COLS = np.array(_JOINT_COLS[list(constants.HINGE_JOINTS)], np.int64)  # [4]
_KEY_IDS = np.array(constants.KEY_BODY_IDS, np.int64)  # [4] rows of RawBatch.body_pos


@jit
def heading_cs(q: np.ndarray) -> tuple[float, float]:
    """Returns (cos, sin) of the heading (yaw of the x axis) of unit quaternion q [4] wxyz."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    hx, hy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
    n = np.sqrt(hx * hx + hy * hy)
    if n > _EPS:
        return hx / n, hy / n
    return 1.0, 0.0


@jit
def put_heading(out: np.ndarray, col: int, c: float, s: float, x: float, y: float, z: float) -> None:
    """Writes the world vector (x, y, z) rotated into the heading frame (cos c, sin s) at out[col:col+3]."""
    out[col] = c * x + s * y
    out[col + 1] = c * y - s * x
    out[col + 2] = z


@jit
def put_tan_norm(out: np.ndarray, col: int, c: float, s: float, q: np.ndarray) -> None:
    """Writes the tan-norm (x axis ‖ z axis) of rotation q [4] in the heading frame at out[col:col+6]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    put_heading(out, col, c, s, 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))
    put_heading(out, col + 3, c, s, 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


@jit
def quat_rotate(q: np.ndarray, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """Returns v rotated by unit quaternion q [4] wxyz (v' = q v q*)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


@jit
def put_euler_tan_norm(out: np.ndarray, col: int, a: float, b: float, g: float) -> None:
    """Writes the tan-norm of Rx(a) Ry(b) Rz(g) (first and third matrix columns) at out[col:col+6]."""
    sa, sb, sc = np.sin(a), np.sin(b), np.sin(g)
    ca, cb, cc = np.cos(a), np.cos(b), np.cos(g)
    out[col] = cb * cc
    out[col + 1] = ca * sc + sa * sb * cc
    out[col + 2] = sa * sc - ca * sb * cc
    out[col + 3] = sb
    out[col + 4] = -sa * cb
    out[col + 5] = ca * cb


@jit
def joint_rows(out: np.ndarray, col: int, dof_pos: np.ndarray) -> None:
    """Writes the 52-D joint encoding of hinge angles dof_pos [28] (rad) at out[col:col+52]."""
    for j in range(_SPHERE_DOFS.shape[0]):
        d = _SPHERE_DOFS[j]
        put_euler_tan_norm(out, col + _SPHERE_COLS[j], dof_pos[d], dof_pos[d + 1], dof_pos[d + 2])
    for j in range(_HINGE_DOFS.shape[0]):
        out[col + _HINGE_COLS[j]] = dof_pos[_HINGE_DOFS[j]]


@jit
def state_row(
    out: np.ndarray,
    rp: np.ndarray,
    rq: np.ndarray,
    lin: np.ndarray,
    ang: np.ndarray | tuple[float, float, float],
    dof_pos: np.ndarray,
    dof_vel: np.ndarray,
    key: np.ndarray,
    op: np.ndarray,
    oq: np.ndarray,
) -> None:
    """Writes one 114-D state (layout in physhsi.features) into out [114]: root pos rp [3], quat rq
    [4], linear velocity lin [3] and world angular velocity ang [3] (array or tuple), DoF
    angles/velocities [28], key body positions key [4, 3], object pose op [3], oq [4]; all world frame."""
    c, s = heading_cs(rq)
    out[0] = rp[2]
    put_tan_norm(out, 1, c, s, rq)
    put_heading(out, 7, c, s, lin[0], lin[1], lin[2])
    put_heading(out, 10, c, s, ang[0], ang[1], ang[2])
    joint_rows(out, 13, dof_pos)
    for k in range(28):
        out[65 + k] = dof_vel[k]
    for k in range(4):
        put_heading(out, 93 + 3 * k, c, s, key[k, 0] - rp[0], key[k, 1] - rp[1], key[k, 2] - rp[2])
    put_heading(out, 105, c, s, op[0] - rp[0], op[1] - rp[1], op[2] - rp[2])
    put_tan_norm(out, 108, c, s, oq)


@jit
def state_features(out: np.ndarray, *rows: np.ndarray) -> None:
    """Fills out [N, 114] with the states of N rows of world-frame inputs, in `state_row` order: root_pos
    [N, 3], root_quat [N, 4], root_linvel [N, 3], root_angvel [N, 3] (world frame), dof_pos [N, 28],
    dof_vel [N, 28], key_pos [N, 4, 3], obj_pos [N, 3], obj_quat [N, 4]."""
    for i in range(out.shape[0]):
        state_row(out[i], *row_at(rows, i))


@jit
def raw_state(out: np.ndarray, *rows: np.ndarray) -> None:
    """Fills out [M, >=114] (first 114 columns) with the states of `RawBatch` rows, in `raw_state_row`
    order: qpos [M, 35], qvel [M, 34] (root angular velocity in the root frame, as MuJoCo's free joint),
    body_pos [M, 15, 3], obj_pos [M, 3], obj_quat [M, 4]."""
    key = np.empty((4, 3))
    for i in range(out.shape[0]):
        raw_state_row(out[i], *row_at(rows, i), key)


@jit
def raw_state_row(
    out: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    body_pos: np.ndarray,
    obj_pos: np.ndarray,
    obj_quat: np.ndarray,
    key: np.ndarray,
) -> None:
    """Writes the state of one `RawBatch` row (qpos [35], qvel [34], body_pos [15, 3], object pose) into
    out[:114]; key [4, 3] is scratch space."""
    q = qpos[3:7]
    ang = quat_rotate(q, qvel[3], qvel[4], qvel[5])
    for k in range(4):
        for d in range(3):
            key[k, d] = body_pos[_KEY_IDS[k], d]
    state_row(out, qpos[0:3], q, qvel[0:3], ang, qpos[7:35], qvel[6:34], key, obj_pos, obj_quat)


@jit
def corner(
    c: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, k: int
) -> tuple[float, float, float]:
    """Returns world corner k (hi[d] where bit d of k is set) of box [lo, hi] [3] in the frame (c, q)."""
    x = hi[0] if k & 1 else lo[0]
    y = hi[1] if k & 2 else lo[1]
    z = hi[2] if k & 4 else lo[2]
    wx, wy, wz = quat_rotate(q, x, y, z)
    return c[0] + wx, c[1] + wy, c[2] + wz


@jit
def center_of(c: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float, float]:
    """Returns the world centre of box [lo, hi] [3] given in the frame (c [3], q [4])."""
    wx, wy, wz = quat_rotate(q, 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2]))
    return c[0] + wx, c[1] + wy, c[2] + wz


@jit
def box_corners(
    out: np.ndarray, center: np.ndarray, quat: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> None:
    """Fills out [N, 8, 3] with the world corners of boxes [lo, hi] [N, 3] given in the frames (center
    [N, 3], quat [N, 4]); corner k takes hi[d] where bit d of k is set."""
    for i in range(out.shape[0]):
        for k in range(8):
            out[i, k, 0], out[i, k, 1], out[i, k, 2] = corner(center[i], quat[i], lo[i], hi[i], k)


@jit
def box_center(out: np.ndarray, center: np.ndarray, quat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Fills out [N, 3] with the world centres of boxes [lo, hi] [N, 3] in the frames (center, quat)."""
    for i in range(out.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = center_of(center[i], quat[i], lo[i], hi[i])


@jit
def heading_points(
    out: np.ndarray, col: int, root_pos: np.ndarray, root_quat: np.ndarray, pts: np.ndarray
) -> None:
    """Writes world points pts [N, K, 3] relative to the root, in its heading frame, at out[:, col:col+3K]."""
    for i in range(out.shape[0]):
        c, s = heading_cs(root_quat[i])
        rp = root_pos[i]
        for k in range(pts.shape[1]):
            p = pts[i, k]
            put_heading(out[i], col + 3 * k, c, s, p[0] - rp[0], p[1] - rp[1], p[2] - rp[2])


@jit
def heading_vectors(out: np.ndarray, col: int, root_quat: np.ndarray, vec: np.ndarray) -> None:
    """Writes world vectors vec [N, 3] (velocities: no root offset) in the heading frame at out[:, col:col+3]."""
    for i in range(out.shape[0]):
        c, s = heading_cs(root_quat[i])
        put_heading(out[i], col, c, s, vec[i, 0], vec[i, 1], vec[i, 2])


@jit
def joint_features(out: np.ndarray, dof_pos: np.ndarray) -> None:
    """Fills out [N, 52] with the joint encodings of hinge angles dof_pos [N, 28] (rad)."""
    for i in range(out.shape[0]):
        joint_rows(out[i], 0, dof_pos[i])


@jit
def rotate_rows(out: np.ndarray, quat: np.ndarray, vec: np.ndarray) -> None:
    """Fills out [N, 3] with vectors vec [N, 3] rotated by unit quaternions quat [N, 4] (local -> world)."""
    for i in range(out.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = quat_rotate(quat[i], vec[i, 0], vec[i, 1], vec[i, 2])

"""Temporally continuous conversion of local rotations to hinge angles (shared by every importer).

A rotation has two intrinsic xyz Euler triples, (a, b, c) and (a + pi, pi - b, c + pi), each defined modulo
2 pi. Converting frame by frame and picking the branch inside the joint limits flips between them near
b = +-90 deg (e.g. a hip flexed to 90 deg while sitting): one frame to the next, angles jump by up to pi.
`continuous_dofs` instead picks, per frame, the branch (after 2 pi unwrapping) closest to the previous
frame; near the gimbal lock (|cos b| small, where a and c are ill-defined) it solves a damped least-squares
problem that keeps the rotation and stays near the previous angles. Joint limits are applied only after
that. `continuous_quats` flips quaternion signs so that consecutive frames have a positive dot product.
"""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import skeleton

LOCK_COS = 0.3  # |cos b| below which a and c are refined by damped least squares (b within ~17 deg of 90)
DAMPING = 3e-2  # rad^2 weight of |e - e_prev|^2 against the squared rotation error (rad^2)
SMOOTH_SIGMA_S = 0.02  # s, Gaussian smoothing of retargeted DoFs (mocap twist / marker glitches)
_TWO_PI = 2.0 * np.pi
_Z = np.array([0.0, 0.0, 1.0])
_SPHERES = [j for j in constants.JOINTS if j.kind == "sphere"]
_HINGES = [j for j in constants.JOINTS if j.kind == "hinge"]


def continuous_quats(quat: np.ndarray) -> np.ndarray:
    """Returns unit quaternions [T, 4] (wxyz) equal to `quat` [T, 4] up to sign, sign-continuous in time:
    each frame has a non-negative dot product with the previous one."""
    q = geo.quat_normalize(np.asarray(quat, dtype=np.float64))
    if q.shape[0] < 2:
        return q
    flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
    sign = np.concatenate([[1.0], np.where(np.cumprod(np.where(flips, -1.0, 1.0)) < 0, -1.0, 1.0)])
    return q * sign[:, None]


def _unwrap_to(e: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Returns angles `e` shifted by multiples of 2 pi to lie within pi of `ref` (same shapes)."""
    return e + _TWO_PI * np.round((ref - e) / _TWO_PI)


def _branches(q: np.ndarray) -> np.ndarray:
    """Returns both Euler triples [..., 2, 3] (rad) of quaternions [..., 4]."""
    a = geo.quat_to_euler_xyz(q)
    b = np.stack([a[..., 0] + np.pi, np.pi - a[..., 1], a[..., 2] + np.pi], axis=-1)
    return np.stack([a, b], axis=-2)


def _damped_refine(
    q: np.ndarray, e: np.ndarray, prev: np.ndarray, lo: np.ndarray, hi: np.ndarray, iters: int = 6
) -> np.ndarray:
    """Returns Euler triples [N, 3] minimising |log(q^-1 R(e))|^2 + DAMPING |e - prev|^2 over the box
    [lo, hi] [N, 3] (projected Gauss-Newton from `e` [N, 3]; `q` [N, 4]; `prev` [N, 3] the previous
    frame's angles, rad). Inside the gimbal lock the limits thus pick among the equivalent solutions."""
    qi = geo.quat_conj(q)

    def resid(x: np.ndarray) -> np.ndarray:
        return geo.quat_to_exp_map(geo.quat_mul(qi, geo.euler_xyz_to_quat(x)))

    eye = np.eye(3)
    for _ in range(iters):
        r = resid(e)
        jac = np.stack([(resid(e + 1e-6 * eye[k]) - r) / 1e-6 for k in range(3)], axis=-1)  # [N, 3, 3]
        jt = np.swapaxes(jac, -1, -2)
        lhs = jt @ jac + DAMPING * eye
        rhs = (jt @ r[..., None])[..., 0] + DAMPING * (e - prev)
        e = e - np.linalg.solve(lhs, rhs[..., None])[..., 0]
    return e


def _track_sphere(q: np.ndarray, first: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Returns Euler triples [T, J, 3] of local rotations `q` [T, J, 4], continuous in time, starting from
    frame-0 angles `first` [J, 3]; `lo`, `hi` [J, 3] the joint limits used inside the gimbal lock."""
    cands = _branches(q)  # [T, J, 2, 3]
    lock = np.abs(np.cos(cands[..., 0, 1])) < LOCK_COS  # [T, J]
    out = np.empty(cands.shape[:1] + cands.shape[1:2] + (3,))
    prev = first
    for t in range(q.shape[0]):
        c = _unwrap_to(cands[t], prev[:, None, :])  # [J, 2, 3]
        k = np.argmin(np.sum((c - prev[:, None, :]) ** 2, axis=-1), axis=-1)
        cur = c[np.arange(c.shape[0]), k]
        m = lock[t]
        if m.any():
            cur[m] = _damped_refine(q[t, m], cur[m], prev[m], lo[m], hi[m])
        out[t] = cur
        prev = cur
    return out


def continuous_dofs(local_quat: np.ndarray, clip_limits: bool = True) -> np.ndarray:
    """Returns hinge angles [T, 28] (rad, DOF_NAMES order) of local body rotations [T, 15, 4] (wxyz, body
    in parent frame), continuous in time: 3-DoF joints as intrinsic xyz Euler angles tracked from frame 0
    (whose branch is chosen inside the joint limits), elbows and knees as their unwrapped swing angle about
    y. With `clip_limits`, the angles are clipped to DOF_LOWER / DOF_UPPER after the tracking."""
    local_quat = np.asarray(local_quat, dtype=np.float64)
    dof = skeleton.local_quats_to_dofs(local_quat, clip_limits=False)  # per-frame; frame 0 seeds the tracking
    bodies = [constants.BODY_INDEX[j.body] for j in _SPHERES]
    q = local_quat[:, bodies]
    first = np.stack([dof[0, j.dofs] for j in _SPHERES])
    lo = np.stack([constants.DOF_LOWER[j.dofs] for j in _SPHERES])
    hi = np.stack([constants.DOF_UPPER[j.dofs] for j in _SPHERES])
    euler = _track_sphere(q, first, lo, hi)
    for i, j in enumerate(_SPHERES):
        dof[:, j.dofs] = euler[:, i]
    for j in _HINGES:
        d = geo.quat_rotate(local_quat[:, constants.BODY_INDEX[j.body]], -_Z)
        dof[:, j.dofs.start] = np.unwrap(np.arctan2(-d[:, 0], -d[:, 2]))
    if clip_limits:
        dof = np.clip(dof, constants.DOF_LOWER, constants.DOF_UPPER)
    return dof


def smooth(x: np.ndarray, fps: float, sigma_s: float = SMOOTH_SIGMA_S) -> np.ndarray:
    """Returns `x` [T, ...] low-pass filtered along time with a Gaussian of `sigma_s` seconds at `fps`
    (edges padded with the end values), or `x` unchanged when the kernel is under one frame."""
    sigma = sigma_s * fps
    if sigma < 0.5 or x.shape[0] < 3:
        return x
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)])
    return np.stack([k @ pad[i : i + 2 * r + 1].reshape(2 * r + 1, -1) for i in range(x.shape[0])]).reshape(
        x.shape
    )


def max_dof_speed(dof_pos: np.ndarray, fps: float) -> float:
    """Returns the largest |finite-difference DoF velocity| (rad/s) of `dof_pos` [T, 28] at `fps`."""
    return float(np.abs(np.diff(dof_pos, axis=0)).max() * fps) if len(dof_pos) > 1 else 0.0

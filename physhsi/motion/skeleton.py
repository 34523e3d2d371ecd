"""Pure-numpy kinematics of the AMP humanoid used by the synthesizer and the importers.

`physhsi.humanoid.kinematics.forward_kinematics` (MuJoCo `mj_kinematics`) stays the reference used for
features; this module gives the same numbers in vectorised numpy (tests check the two agree) plus the
conversions between per-body local rotations and hinge DoFs, and geometry measurements (lowest point).
"""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants

_X, _Y, _Z = np.eye(3)


def dofs_to_local_quats(dof_pos: np.ndarray) -> np.ndarray:
    """Returns local body rotations [..., 15, 4] (wxyz, body in parent frame; pelvis = identity) of hinge
    angles `dof_pos` [..., 28] rad: Rx @ Ry @ Rz for 3-DoF joints, Ry for elbows and knees."""
    dof_pos = np.asarray(dof_pos, dtype=np.float64)
    out = geo.quat_identity((*dof_pos.shape[:-1], constants.NUM_BODIES))
    for j in constants.JOINTS:
        b = constants.BODY_INDEX[j.body]
        if j.kind == "sphere":
            out[..., b, :] = geo.euler_xyz_to_quat(dof_pos[..., j.dofs])
        else:
            out[..., b, :] = geo.quat_from_axis_angle(_Y, dof_pos[..., j.dofs.start])
    return out


def _euler_in_limits(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Returns the intrinsic-xyz Euler triple [..., 3] of `q` out of the two equivalent ones that
    violates the limits [3] least (y beyond +-90 deg needs the second branch)."""
    a = geo.quat_to_euler_xyz(q)
    b = np.stack([a[..., 0] + np.pi, np.pi - a[..., 1], a[..., 2] + np.pi], axis=-1)
    b = (b + np.pi) % (2 * np.pi) - np.pi

    def violation(e: np.ndarray) -> np.ndarray:
        return np.sum(np.maximum(lo - e, 0.0) + np.maximum(e - hi, 0.0), axis=-1)

    best = np.where((violation(b) < violation(a) - 1e-9)[..., None], b, a)
    bad = violation(best) > 1e-9
    if np.any(bad):  # out of range (often near gimbal lock, b ~ +-90 deg): best rotation inside the limits
        best = best.copy()
        best[bad] = _refine_in_limits(np.broadcast_to(q, (*best.shape[:-1], 4))[bad], best[bad], lo, hi)
    return best


def _refine_in_limits(
    q: np.ndarray, e: np.ndarray, lo: np.ndarray, hi: np.ndarray, iters: int = 25
) -> np.ndarray:
    """Returns Euler triples [N, 3] inside [lo, hi] whose rotation is closest to `q` [N, 4]: damped
    Gauss-Newton on the rotation error, projected onto the box after each step."""
    # near b = -+90 deg only a -+ c matters: start from that combination split evenly between a and c
    e = e.copy()
    near = np.abs(np.cos(e[:, 1])) < 0.3
    comb = np.angle(np.exp(1j * (e[:, 0] + np.sign(e[:, 1]) * e[:, 2])))
    e[near, 0] = 0.5 * comb[near]
    e[near, 2] = 0.5 * np.sign(e[near, 1]) * comb[near]
    e = np.clip(e, lo, hi)
    qi = geo.quat_conj(q)

    def resid(x: np.ndarray) -> np.ndarray:
        return geo.quat_to_exp_map(geo.quat_mul(qi, geo.euler_xyz_to_quat(x)))

    lam = np.full(e.shape[0], 1e-2)
    r = resid(e)
    cost = np.sum(r * r, axis=-1)
    for _ in range(iters):
        jac = np.stack([(resid(e + 1e-5 * np.eye(3)[k]) - r) / 1e-5 for k in range(3)], axis=-1)  # [N, 3, 3]
        jt = np.swapaxes(jac, -1, -2)
        step = np.linalg.solve(jt @ jac + lam[:, None, None] * np.eye(3), (jt @ r[..., None]))[..., 0]
        cand = np.clip(e - step, lo, hi)
        r_c = resid(cand)
        c_c = np.sum(r_c * r_c, axis=-1)
        ok = c_c < cost  # Levenberg-Marquardt: keep improving steps, otherwise damp harder
        e = np.where(ok[:, None], cand, e)
        r = np.where(ok[:, None], r_c, r)
        cost = np.where(ok, c_c, cost)
        lam = np.where(ok, lam * 0.3, lam * 10.0)
    return e


def local_quats_to_dofs(local_quat: np.ndarray, clip_limits: bool = True) -> np.ndarray:
    """Returns hinge angles [..., 28] rad of local body rotations [..., 15, 4] (wxyz): the intrinsic xyz
    Euler angles of each 3-DoF joint (branch chosen inside the joint limits where possible) and the Euler
    y angle of elbows and knees. With `clip_limits`, angles are clipped to DOF_LOWER / DOF_UPPER."""
    local_quat = np.asarray(local_quat, dtype=np.float64)
    dof = np.zeros((*local_quat.shape[:-2], constants.NUM_DOFS))
    for j in constants.JOINTS:
        q = local_quat[..., constants.BODY_INDEX[j.body], :]
        lo, hi = constants.DOF_LOWER[j.dofs], constants.DOF_UPPER[j.dofs]
        if j.kind == "sphere":
            dof[..., j.dofs] = _euler_in_limits(q, lo, hi)
        else:
            # swing of the child's bone axis (-z) in the x-z plane: robust to small off-axis components
            d = geo.quat_rotate(q, -_Z)
            dof[..., j.dofs.start] = np.arctan2(-d[..., 0], -d[..., 2])
    if clip_limits:
        dof = np.clip(dof, constants.DOF_LOWER, constants.DOF_UPPER)
    return dof


def fk(root_pos: np.ndarray, root_quat: np.ndarray, dof_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns world body positions [..., 15, 3] (m) and orientations [..., 15, 4] (wxyz) of the humanoid
    with root pose `root_pos` [..., 3], `root_quat` [..., 4] and hinge angles `dof_pos` [..., 28]."""
    local = dofs_to_local_quats(dof_pos)
    return chain_fk(
        np.asarray(root_pos, float),
        np.asarray(root_quat, float),
        local,
        constants.BODY_OFFSETS,
        constants.PARENTS,
    )


def chain_fk(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    local_quat: np.ndarray,
    offsets: np.ndarray,
    parents: tuple[int, ...] | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Returns world joint positions [..., J, 3] and rotations [..., J, 4] of any tree (parents[j] < j,
    root first) from the root pose, local rotations [..., J, 4] (root entry ignored) and rest offsets
    [J, 3] of each joint in its parent frame (poselib-style forward kinematics)."""
    n = len(parents)
    pos = [np.asarray(root_pos, float)]
    rot = [geo.quat_normalize(root_quat)]
    for j in range(1, n):
        p = int(parents[j])
        pos.append(pos[p] + geo.quat_rotate(rot[p], offsets[j]))
        rot.append(geo.quat_mul(rot[p], local_quat[..., j, :]))
    return np.stack(pos, axis=-2), np.stack(rot, axis=-2)


def geom_lowest_z(body_pos: np.ndarray, body_quat: np.ndarray) -> np.ndarray:
    """Returns the lowest world z [..., G] (m) of every collision geom in `constants.GEOMS`, given world
    body positions [..., 15, 3] and orientations [..., 15, 4]."""
    out = []
    for g in constants.GEOMS:
        b = constants.BODY_INDEX[g.body]
        p, q = body_pos[..., b, :], body_quat[..., b, :]
        if g.kind == "sphere":
            out.append(p[..., 2] + geo.quat_rotate(q, np.array(g.pos))[..., 2] - g.size[0])
        elif g.kind == "capsule":
            assert g.fromto is not None
            a = geo.quat_rotate(q, np.array(g.fromto[:3]))[..., 2]
            c = geo.quat_rotate(q, np.array(g.fromto[3:]))[..., 2]
            out.append(p[..., 2] + np.minimum(a, c) - g.size[0])
        else:
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            local = np.array(g.pos) + corners * np.array(g.size)
            z = geo.quat_rotate(q[..., None, :], local)[..., 2]
            out.append(p[..., 2] + z.min(axis=-1))
    return np.stack(out, axis=-1)


GEOM_NAMES: tuple[str, ...] = tuple(g.name for g in constants.GEOMS)
GEOM_BODY: tuple[int, ...] = tuple(constants.BODY_INDEX[g.body] for g in constants.GEOMS)


def foot_sole_z(body_pos: np.ndarray, body_quat: np.ndarray) -> np.ndarray:
    """Returns the lowest z [..., 2] (m) of the (right, left) foot boxes."""
    low = geom_lowest_z(body_pos, body_quat)
    return np.stack([low[..., GEOM_NAMES.index("right_foot")], low[..., GEOM_NAMES.index("left_foot")]], -1)

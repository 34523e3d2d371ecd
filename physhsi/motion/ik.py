"""Analytic two-link inverse kinematics for the humanoid's legs and arms (used by the synthesizer).

A limb is a 3-DoF joint (hip / shoulder, Rx Ry Rz) then a y hinge (knee / elbow) with both segments along
the body's -z axis in the rest pose. Given the parent body's world pose and a world target for the end
body (ankle / wrist origin), the hinge angle follows from the law of cosines and the 3-DoF rotation from
matching the limb direction and a hinge-axis hint (which way the knee / elbow axis should point).
"""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import skeleton

_Y = np.array([0.0, 1.0, 0.0])
REACH = 0.999  # fraction of the full limb length a target is clamped to (keeps the hinge off its singularity)


def _norm(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _basis(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Returns matrices [..., 3, 3] with columns (a, b', a x b'), b' = b made perpendicular to unit a."""
    b = _norm(b - np.sum(a * b, -1, keepdims=True) * a)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def two_link(
    parent_quat: np.ndarray,
    root: np.ndarray,
    target: np.ndarray,
    lengths: tuple[float, float],
    axis_hint: np.ndarray,
    bend_sign: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns (local rotation [..., 4] of the 3-DoF joint in the parent frame, hinge angle [...] rad, world
    rotation [..., 4] of the first segment) so that the chain from `root` [..., 3] reaches `target`
    [..., 3] (clamped to REACH of full length). `bend_sign` +1 bends the hinge like a knee, -1 like an
    elbow; `axis_hint` [..., 3] is the world direction the hinge (y) axis should point to."""
    l1, l2 = lengths
    d = target - root
    dist = np.clip(np.linalg.norm(d, axis=-1), 1e-6, REACH * (l1 + l2))
    cos_inner = np.clip((l1 * l1 + l2 * l2 - dist * dist) / (2 * l1 * l2), -1.0, 1.0)
    hinge = bend_sign * (np.pi - np.arccos(cos_inner))
    # limb vector in the first segment's frame: (0,0,-l1) + Ry(hinge) (0,0,-l2)
    v = np.stack([-l2 * np.sin(hinge), np.zeros_like(hinge), -l1 - l2 * np.cos(hinge)], axis=-1)
    a_local = _basis(_norm(v), np.broadcast_to(_Y, v.shape))
    b_world = _basis(_norm(d), np.broadcast_to(axis_hint, d.shape))
    world = geo.matrix_to_quat(b_world @ np.swapaxes(a_local, -1, -2))
    local = geo.quat_mul(geo.quat_conj(parent_quat), world)
    return local, hinge, world


def _joint(name: str) -> constants.JointSpec:
    return next(j for j in constants.JOINTS if j.name == name)


def set_sphere(dof: np.ndarray, joint: str, local_quat: np.ndarray) -> None:
    """Writes the Euler-xyz angles of `local_quat` [T, 4] (branch inside the limits, then clipped) into
    the DoFs of `joint` in `dof` [T, 28] (in place)."""
    j = _joint(joint)
    lo, hi = constants.DOF_LOWER[j.dofs], constants.DOF_UPPER[j.dofs]
    dof[:, j.dofs] = np.clip(skeleton._euler_in_limits(local_quat, lo, hi), lo, hi)


def solve_leg(
    dof: np.ndarray,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    side: str,
    ankle_target: np.ndarray,
    foot_quat: np.ndarray,
) -> None:
    """Sets hip, knee and ankle DoFs of `side` in `dof` [T, 28] (in place) so the foot body origin reaches
    `ankle_target` [T, 3] (world, m) with world orientation `foot_quat` [T, 4]; the knee axis follows the
    foot's y axis so knees point where the foot points."""
    thigh = constants.BODY_INDEX[f"{side}_thigh"]
    hip = root_pos + geo.quat_rotate(root_quat, constants.BODY_OFFSETS[thigh])
    lengths = (float(-constants.BODY_OFFSETS[thigh + 1][2]), float(-constants.BODY_OFFSETS[thigh + 2][2]))
    hint = geo.quat_rotate(foot_quat, _Y)
    local, knee, world = two_link(root_quat, hip, ankle_target, lengths, hint, +1.0)
    set_sphere(dof, f"{side}_hip", local)
    kj = _joint(f"{side}_knee")
    dof[:, kj.dofs.start] = np.clip(
        knee, constants.DOF_LOWER[kj.dofs.start], constants.DOF_UPPER[kj.dofs.start]
    )
    shin = geo.quat_mul(world, geo.quat_from_axis_angle(_Y, knee))
    set_sphere(dof, f"{side}_ankle", geo.quat_mul(geo.quat_conj(shin), foot_quat))


def solve_arm(
    dof: np.ndarray, root_pos: np.ndarray, root_quat: np.ndarray, side: str, hand_target: np.ndarray
) -> None:
    """Sets shoulder and elbow DoFs of `side` in `dof` [T, 28] (in place) so the hand body origin reaches
    `hand_target` [T, 3] (world, m); spine and neck DoFs in `dof` must already be final. The elbow axis
    follows the torso's y axis (elbows bend in the torso's sagittal plane, pointing back/out)."""
    pos, quat = skeleton.fk(root_pos, root_quat, dof)
    upper = constants.BODY_INDEX[f"{side}_upper_arm"]
    torso_q = quat[:, constants.PARENTS[upper]]
    lengths = (float(-constants.BODY_OFFSETS[upper + 1][2]), float(-constants.BODY_OFFSETS[upper + 2][2]))
    hint = geo.quat_rotate(torso_q, _Y)
    local, elbow, _ = two_link(torso_q, pos[:, upper], hand_target, lengths, hint, -1.0)
    set_sphere(dof, f"{side}_shoulder", local)
    ej = _joint(f"{side}_elbow")
    dof[:, ej.dofs.start] = np.clip(
        elbow, constants.DOF_LOWER[ej.dofs.start], constants.DOF_UPPER[ej.dofs.start]
    )


def max_pelvis_height(
    root_xy: np.ndarray, root_quat: np.ndarray, ankle_targets: list[np.ndarray], margin: float = 0.985
) -> np.ndarray:
    """Returns the highest pelvis z [T] (m) at which both hips still reach their ankle targets [T, 3]
    (sides right, left) within `margin` of full leg length, for pelvis xy [T, 2] and orientation [T, 4]."""
    out = np.full(root_xy.shape[0], np.inf)
    for side, target in zip(("right", "left"), ankle_targets, strict=True):
        thigh = constants.BODY_INDEX[f"{side}_thigh"]
        leg = float(-constants.BODY_OFFSETS[thigh + 1][2] - constants.BODY_OFFSETS[thigh + 2][2]) * margin
        hip_off = geo.quat_rotate(root_quat, constants.BODY_OFFSETS[thigh])
        horiz = np.linalg.norm(root_xy + hip_off[:, :2] - target[:, :2], axis=-1)
        reach = np.sqrt(np.maximum(leg * leg - horiz * horiz, 0.0))
        out = np.minimum(out, target[:, 2] + reach - hip_off[:, 2])
    return out

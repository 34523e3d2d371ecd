"""Task rewards r_G and success tests for sit, lie and carry. Pure batched numpy: inputs [N, ...] -> [N].

All positions are world frame (m); velocities are finite differences of positions over the control step
`dt` (s), as InterScene/TokenHSI do. Every reward lies in [0, 1]. Notation: p = root (pelvis) position,
ṗ = (p - p_prev) / dt, d = unit horizontal direction from the root to the goal, v* = target speed (m/s),
f = the root's horizontal facing direction (heading x axis), Δ = goal - p.
"""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo

FAR_RADIUS_SQ = 0.5  # m^2: inside this squared horizontal distance the walking term is saturated
HANDHELD_RADIUS = 0.7  # m: hands only count while the box is this close (horizontally) to the root
CARRY_NEAR = 0.5  # m: box this close (horizontally) to its target saturates the carry-velocity term
LIFT_MARGIN = 0.2  # m: the box must be this far above its resting height for the carry velocity term
PUTDOWN_XY = 0.1  # m
PUTDOWN_Z = 0.02  # m


def _unit_xy(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns (unit horizontal direction [N,2], horizontal length [N]) of vectors [N,3]."""
    xy = v[:, :2]
    n = np.linalg.norm(xy, axis=1)
    return xy / np.maximum(n, 1e-9)[:, None], n


def _speed_term(d: np.ndarray, vel_xy: np.ndarray, target_speed: float, k: float) -> np.ndarray:
    """Returns exp(-k * max(v* - d·v, 0)^2), zeroed when not moving towards the goal (d·v <= 0)."""
    along = np.sum(d * vel_xy, axis=1)
    term = np.exp(-k * np.maximum(target_speed - along, 0.0) ** 2)
    return np.where(along > 0.0, term, 0.0)


def far_reward(
    root_pos: np.ndarray,
    prev_root_pos: np.ndarray,
    root_quat: np.ndarray,
    goal: np.ndarray,
    dt: float,
    target_speed: float = 1.5,
    progress_weight: float = 0.0,
) -> np.ndarray:
    """Returns the approach ("far") reward [N] in [0, 1] for walking to `goal` [N,3].

    far = 0.5 exp(-0.5 |Δxy|^2) + 0.4 exp(-2 max(v* - d·ṗ, 0)^2) [0 if d·ṗ <= 0] + 0.1 max(f·d, 0),
    and far = 1 once |Δxy|^2 < 0.5 (InterScene sit, ASE location reward). With `progress_weight` w > 0,
    far = (far + w clip(d·ṗ / v*, 0, 1)) / (1 + w) outside that radius (still 1 inside it).
    """
    d, dist = _unit_xy(goal - root_pos)
    vel = (root_pos - prev_root_pos)[:, :2] / dt
    facing = geo.quat_rotate(root_quat, np.array([1.0, 0.0, 0.0]))[:, :2]
    facing = facing / np.maximum(np.linalg.norm(facing, axis=1, keepdims=True), 1e-9)
    far = (
        0.5 * np.exp(-0.5 * dist**2)
        + 0.4 * _speed_term(d, vel, target_speed, 2.0)
        + 0.1 * np.maximum(np.sum(facing * d, axis=1), 0.0)
    )
    if progress_weight > 0.0:
        progress = np.clip(np.sum(d * vel, axis=1) / target_speed, 0.0, 1.0)
        far = (far + progress_weight * progress) / (1.0 + progress_weight)
    return np.where(dist**2 < FAR_RADIUS_SQ, 1.0, far)


def sit_reward(
    *,
    root_pos: np.ndarray,
    prev_root_pos: np.ndarray,
    root_quat: np.ndarray,
    obj_pos: np.ndarray,
    sit_target: np.ndarray,
    dt: float,
    target_speed: float = 1.5,
    progress_weight: float = 0.0,
) -> np.ndarray:
    """Returns the sit reward [N] in [0, 1]: r = 0.7 near + 0.3 far.

    near = exp(-10 |x_sit - p|^2) (3-D, the hip reaching the sit target); far = `far_reward` towards the
    object origin `obj_pos`.
    """
    near = np.exp(-10.0 * np.sum((sit_target - root_pos) ** 2, axis=1))
    far = far_reward(root_pos, prev_root_pos, root_quat, obj_pos, dt, target_speed, progress_weight)
    return 0.7 * near + 0.3 * far


def lie_reward(
    *,
    root_pos: np.ndarray,
    prev_root_pos: np.ndarray,
    root_quat: np.ndarray,
    head_pos: np.ndarray,
    obj_pos: np.ndarray,
    hip_target: np.ndarray,
    head_target: np.ndarray,
    dt: float,
    target_speed: float = 1.5,
    progress_weight: float = 0.0,
) -> np.ndarray:
    """Returns the staged lie reward [N] in [0, 1]: r = 0.3 far + 0.4 hip + 0.3 hip · head.

    Walk stage: far = `far_reward` towards the bed origin; sit stage: hip = exp(-10 |x_hip* - p|^2);
    lie stage: head = exp(-10 |x_head* - x_head|^2), gated by `hip` so the head only pays once the
    pelvis is on its target (the character sits first, then lies back).
    """
    far = far_reward(root_pos, prev_root_pos, root_quat, obj_pos, dt, target_speed, progress_weight)
    hip = np.exp(-10.0 * np.sum((hip_target - root_pos) ** 2, axis=1))
    head = np.exp(-10.0 * np.sum((head_target - head_pos) ** 2, axis=1))
    return 0.3 * far + 0.4 * hip + 0.3 * hip * head


def carry_reward(
    *,
    root_pos: np.ndarray,
    prev_root_pos: np.ndarray,
    hand_pos: np.ndarray,
    box_pos: np.ndarray,
    prev_box_pos: np.ndarray,
    box_rest_z: np.ndarray,
    target: np.ndarray,
    dt: float,
    target_speed: float = 1.5,
) -> np.ndarray:
    """Returns the carry reward [N] in [0, 1] = 0.2 (walk + handheld + carry_vel + carry_pos + putdown).

    walk      = exp(-5 (v* - d_box·ṗ)^2) [0 if moving away]; 1 within 0.5 m (horizontal) of the box
                or once the box is within 0.5 m of its target.
    handheld  = exp(-5 |mean(hands) - x_box|^2); 0 while the box is > 0.7 m (horizontal) from the root.
    carry_vel = exp(-5 (v* - d_tar·ẋ_box)^2) [0 if moving away or the box is below rest + 0.2 m, so
                kicking does not pay]; 1 within 0.5 m (horizontal) of the target.
    carry_pos = exp(-10 |x_tar - x_box|^2).
    putdown   = 1 when |z_box - z_tar| <= 0.02 m and the horizontal error <= 0.1 m.
    `hand_pos` is [N, 2, 3]; `box_rest_z` [N] is the box centre height when resting on the floor.
    (TokenHSI carry, section 3.3 of the method notes.)
    """
    d_box, dist_box = _unit_xy(box_pos - root_pos)
    root_vel = (root_pos - prev_root_pos)[:, :2] / dt
    d_tar, dist_tar = _unit_xy(target - box_pos)
    walk_done = (dist_box < 0.5) | (dist_tar < CARRY_NEAR)
    walk = np.where(walk_done, 1.0, _speed_term(d_box, root_vel, target_speed, 5.0))
    hands = hand_pos.mean(axis=1)
    handheld = np.exp(-5.0 * np.sum((hands - box_pos) ** 2, axis=1))
    handheld = np.where(dist_box > HANDHELD_RADIUS, 0.0, handheld)
    box_vel = (box_pos - prev_box_pos)[:, :2] / dt
    lifted = box_pos[:, 2] > box_rest_z + LIFT_MARGIN
    carry_vel = np.where(lifted, _speed_term(d_tar, box_vel, target_speed, 5.0), 0.0)
    carry_vel = np.where(dist_tar < CARRY_NEAR, 1.0, carry_vel)
    carry_pos = np.exp(-10.0 * np.sum((target - box_pos) ** 2, axis=1))
    putdown = ((np.abs(box_pos[:, 2] - target[:, 2]) <= PUTDOWN_Z) & (dist_tar <= PUTDOWN_XY)).astype(float)
    return 0.2 * (walk + handheld + carry_vel + carry_pos + putdown)


def sit_success(root_pos: np.ndarray, sit_target: np.ndarray, threshold: float = 0.2) -> np.ndarray:
    """Returns bool [N]: the hip (root) is within `threshold` m (3-D) of the sit target."""
    return np.linalg.norm(sit_target - root_pos, axis=1) < threshold


def lie_success(
    root_pos: np.ndarray,
    head_pos: np.ndarray,
    hip_target: np.ndarray,
    head_target: np.ndarray,
    threshold: float = 0.3,
) -> np.ndarray:
    """Returns bool [N]: hip and head are both within `threshold` m of their targets."""
    hip_ok = np.linalg.norm(hip_target - root_pos, axis=1) < threshold
    return hip_ok & (np.linalg.norm(head_target - head_pos, axis=1) < threshold)


def carry_success(box_pos: np.ndarray, target: np.ndarray, threshold: float = 0.2) -> np.ndarray:
    """Returns bool [N]: the box centre is within `threshold` m (3-D) of its target location."""
    return np.linalg.norm(target - box_pos, axis=1) < threshold

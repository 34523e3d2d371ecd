"""Task rewards r_G and success tests for sit, lie and carry. Pure batched functions: inputs [N, ...] -> [N],
compiled row loops (see `physhsi.kernels`; each public function validates and calls one).

All positions are world frame (m); velocities are finite differences of positions over the control step
`dt` (s), as InterScene/TokenHSI do. Every reward lies in [0, 1]. Notation: p = root (pelvis) position,
ṗ = (p - p_prev) / dt, d = unit horizontal direction from the root to the goal, v* = target speed (m/s),
f = the root's horizontal facing direction (heading x axis), Δ = goal - p.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from physhsi.kernels import jit, map_rows

FAR_RADIUS_SQ = 0.5  # m^2: inside this squared horizontal distance the walking term is saturated
HANDHELD_RADIUS = 0.7  # m: hands only count while the box is this close (horizontally) to the root
CARRY_NEAR = 0.5  # m: box this close (horizontally) to its target saturates the carry-velocity term
LIFT_MARGIN = 0.2  # m: the box must be this far above its resting height for the carry velocity term
PUTDOWN_XY = 0.1  # m
PUTDOWN_Z = 0.02  # m


@jit
def _unit_xy(dx: float, dy: float) -> tuple[float, float, float]:
    """Returns (unit horizontal direction x, y, horizontal length) of the vector (dx, dy)."""
    n = np.sqrt(dx * dx + dy * dy)
    m = max(n, 1e-9)
    return dx / m, dy / m, n


@jit
def _speed_term(dx: float, dy: float, vx: float, vy: float, target_speed: float, k: float) -> float:
    """Returns exp(-k * max(v* - d·v, 0)^2), 0 when not moving towards the goal (d·v <= 0)."""
    along = dx * vx + dy * vy
    if not along > 0.0:
        return 0.0
    gap = max(target_speed - along, 0.0)
    return np.exp(-k * gap * gap)


@jit
def _sq_dist(a: np.ndarray, b: np.ndarray) -> float:
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2


@jit
def _far(
    rp: np.ndarray, prp: np.ndarray, rq: np.ndarray, goal: np.ndarray, dt: float, v: float, w: float
) -> float:
    """One row of `far_reward` (root pos rp [3], previous prp [3], root quat rq [4], goal [3])."""
    dx, dy, dist = _unit_xy(goal[0] - rp[0], goal[1] - rp[1])
    if dist * dist < FAR_RADIUS_SQ:
        return 1.0
    vx, vy = (rp[0] - prp[0]) / dt, (rp[1] - prp[1]) / dt
    qw, qx, qy, qz = rq[0], rq[1], rq[2], rq[3]
    fx, fy = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz)  # heading x axis, horizontal
    fn = max(np.sqrt(fx * fx + fy * fy), 1e-9)
    far = (
        0.5 * np.exp(-0.5 * dist * dist)
        + 0.4 * _speed_term(dx, dy, vx, vy, v, 2.0)
        + 0.1 * max((fx * dx + fy * dy) / fn, 0.0)
    )
    if w > 0.0:
        progress = min(max((dx * vx + dy * vy) / v, 0.0), 1.0)
        far = (far + w * progress) / (1.0 + w)
    return far


@jit
def sit_row(
    rp: np.ndarray,
    prp: np.ndarray,
    rq: np.ndarray,
    obj: np.ndarray,
    target: np.ndarray,
    dt: float,
    v: float,
    w: float,
) -> float:
    """One row of `sit_reward` (all [3] / [4] vectors of one env)."""
    return 0.7 * np.exp(-10.0 * _sq_dist(target, rp)) + 0.3 * _far(rp, prp, rq, obj, dt, v, w)


@jit
def lie_row(
    rp: np.ndarray,
    prp: np.ndarray,
    rq: np.ndarray,
    head: np.ndarray,
    obj: np.ndarray,
    hip_t: np.ndarray,
    head_t: np.ndarray,
    dt: float,
    v: float,
    w: float,
) -> float:
    """One row of `lie_reward`."""
    far = _far(rp, prp, rq, obj, dt, v, w)
    hip = np.exp(-10.0 * _sq_dist(hip_t, rp))
    return 0.3 * far + 0.4 * hip + 0.3 * hip * np.exp(-10.0 * _sq_dist(head_t, head))


@jit
def carry_row(
    rp: np.ndarray,
    prp: np.ndarray,
    hands: np.ndarray,
    box: np.ndarray,
    prev_box: np.ndarray,
    rest_z: float,
    target: np.ndarray,
    dt: float,
    v: float,
) -> float:
    """One row of `carry_reward` (hands [2, 3]); see its docstring."""
    bx, by, dist_box = _unit_xy(box[0] - rp[0], box[1] - rp[1])
    tx, ty, dist_tar = _unit_xy(target[0] - box[0], target[1] - box[1])
    if dist_box < 0.5 or dist_tar < CARRY_NEAR:
        walk = 1.0
    else:
        walk = _speed_term(bx, by, (rp[0] - prp[0]) / dt, (rp[1] - prp[1]) / dt, v, 5.0)
    handheld = 0.0
    if not dist_box > HANDHELD_RADIUS:
        hx, hy, hz = (
            0.5 * (hands[0, 0] + hands[1, 0]),
            0.5 * (hands[0, 1] + hands[1, 1]),
            0.5 * (hands[0, 2] + hands[1, 2]),
        )
        handheld = np.exp(-5.0 * ((hx - box[0]) ** 2 + (hy - box[1]) ** 2 + (hz - box[2]) ** 2))
    carry_vel = 0.0
    if box[2] > rest_z + LIFT_MARGIN:
        vx, vy = (box[0] - prev_box[0]) / dt, (box[1] - prev_box[1]) / dt
        carry_vel = _speed_term(tx, ty, vx, vy, v, 5.0)
    if dist_tar < CARRY_NEAR:
        carry_vel = 1.0
    carry_pos = np.exp(-10.0 * _sq_dist(target, box))
    putdown = 1.0 if abs(box[2] - target[2]) <= PUTDOWN_Z and dist_tar <= PUTDOWN_XY else 0.0
    return 0.2 * (walk + handheld + carry_vel + carry_pos + putdown)


# The batched forms of the row functions (the fused step, `physhsi.envs.step_kernel`, calls the rows).
_far_rows = map_rows(_far)
_sit_rows = map_rows(sit_row)
_lie_rows = map_rows(lie_row)
_carry_rows = map_rows(carry_row)


def _f64(*arrays: np.ndarray) -> list[np.ndarray]:
    return [np.asarray(a, dtype=np.float64) for a in arrays]


def _batched(rows: Callable[..., None], scalars: tuple[float, ...], *arrays: np.ndarray) -> np.ndarray:
    """Returns float64 [N]: the batched row function `rows` over `arrays` (as float64, N rows each)."""
    a = _f64(*arrays)
    out = np.empty(len(a[0]))
    rows(out, scalars, *a)
    return out


@dataclass(frozen=True)
class Approach:
    """What the approach ("far") reward of walking to a goal reads, batched over N: root_pos [N, 3],
    prev_root_pos [N, 3] (one control step earlier), root_quat [N, 4] wxyz, goal [N, 3] (world, m),
    dt (s, the control step), target_speed v* (m/s) and progress_weight w (see `far_reward`)."""

    root_pos: np.ndarray
    prev_root_pos: np.ndarray
    root_quat: np.ndarray
    goal: np.ndarray
    dt: float
    target_speed: float = 1.5
    progress_weight: float = 0.0

    def scalars(self) -> tuple[float, float, float]:
        """Returns (dt, target_speed, progress_weight) as floats, the row functions' trailing arguments."""
        return float(self.dt), float(self.target_speed), float(self.progress_weight)


def far_reward(approach: Approach) -> np.ndarray:
    """Returns the approach ("far") reward [N] in [0, 1] for walking to `approach.goal` [N,3].

    far = 0.5 exp(-0.5 |Δxy|^2) + 0.4 exp(-2 max(v* - d·ṗ, 0)^2) [0 if d·ṗ <= 0] + 0.1 max(f·d, 0),
    and far = 1 once |Δxy|^2 < 0.5 (InterScene sit, ASE location reward). With `progress_weight` w > 0,
    far = (far + w clip(d·ṗ / v*, 0, 1)) / (1 + w) outside that radius (still 1 inside it).
    """
    a = approach
    return _batched(_far_rows, a.scalars(), a.root_pos, a.prev_root_pos, a.root_quat, a.goal)


def sit_reward(approach: Approach, sit_target: np.ndarray) -> np.ndarray:
    """Returns the sit reward [N] in [0, 1]: r = 0.7 near + 0.3 far.

    near = exp(-10 |x_sit - p|^2) (3-D, the hip reaching the sit target [N, 3]); far = `far_reward`
    towards the object origin (`approach.goal`).
    """
    a = approach
    return _batched(_sit_rows, a.scalars(), a.root_pos, a.prev_root_pos, a.root_quat, a.goal, sit_target)


def lie_reward(
    approach: Approach, head_pos: np.ndarray, hip_target: np.ndarray, head_target: np.ndarray
) -> np.ndarray:
    """Returns the staged lie reward [N] in [0, 1]: r = 0.3 far + 0.4 hip + 0.3 hip · head.

    Walk stage: far = `far_reward` towards the bed origin (`approach.goal`); sit stage: hip =
    exp(-10 |x_hip* - p|^2); lie stage: head = exp(-10 |x_head* - x_head|^2), gated by `hip` so the head
    only pays once the pelvis is on its target (the character sits first, then lies back). head_pos,
    hip_target, head_target [N, 3] (world, m).
    """
    a = approach
    arrays = (a.root_pos, a.prev_root_pos, a.root_quat, head_pos, a.goal, hip_target, head_target)
    return _batched(_lie_rows, a.scalars(), *arrays)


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
    arrays = (root_pos, prev_root_pos, hand_pos, box_pos, prev_box_pos, box_rest_z, target)
    return _batched(_carry_rows, (float(dt), float(target_speed)), *arrays)


@jit
def within(a: np.ndarray, b: np.ndarray, threshold: float) -> bool:
    """Returns |a - b| (3-D) < threshold for two [3] vectors."""
    return np.sqrt(_sq_dist(a, b)) < threshold


@jit
def _within(a: np.ndarray, b: np.ndarray, threshold: float) -> np.ndarray:
    """Returns bool [N]: |a - b| (3-D, rows of [N, 3]) < threshold."""
    out = np.empty(a.shape[0], np.bool_)
    for i in range(a.shape[0]):
        out[i] = within(a[i], b[i], threshold)
    return out


def sit_success(root_pos: np.ndarray, sit_target: np.ndarray, threshold: float = 0.2) -> np.ndarray:
    """Returns bool [N]: the hip (root) is within `threshold` m (3-D) of the sit target."""
    rp, target = _f64(root_pos, sit_target)
    return _within(rp, target, float(threshold))


def lie_success(
    root_pos: np.ndarray,
    head_pos: np.ndarray,
    hip_target: np.ndarray,
    head_target: np.ndarray,
    threshold: float = 0.3,
) -> np.ndarray:
    """Returns bool [N]: hip and head are both within `threshold` m of their targets."""
    rp, head, hip_t, head_t = _f64(root_pos, head_pos, hip_target, head_target)
    return _within(rp, hip_t, float(threshold)) & _within(head, head_t, float(threshold))


def carry_success(box_pos: np.ndarray, target: np.ndarray, threshold: float = 0.2) -> np.ndarray:
    """Returns bool [N]: the box centre is within `threshold` m (3-D) of its target location."""
    box, t = _f64(box_pos, target)
    return _within(box, t, float(threshold))

"""One compiled pass over the M envs after the physics: observation, task reward, success and failure.

The vector env's step used to call the public batched functions one after the other (state features,
box corners, goal, clip, reward, success, fall, blow-up): each call costs a few microseconds of dispatch
whatever M is, together ~5 us per env at M = 16, a third of the budget of issue 13. `evaluate` computes the
same quantities for every row in one call, from the same row functions the public ones use
(`kernels.raw_state_row`, `kernels.corner`, `rewards.sit_row` ...), so the two paths cannot drift apart
(`tests/integration/test_env_step_kernel.py` checks that they agree).
"""

from __future__ import annotations

import numpy as np

from physhsi import features, kernels
from physhsi.envs import rewards
from physhsi.humanoid import constants

SIT, LIE, CARRY = 0, 1, 2  # `kind` of evaluate: which goal / reward / success
LIE_SUCCESS = 0.30  # m, paper section 7.1: hip and head both this close
# m/s and rad/s: no humanoid body or joint legitimately moves this fast (mocap joints stay under 25 rad/s).
MAX_SPEED = 200.0
_HEAD = constants.HEAD_ID
_HANDS = np.array(constants.HAND_IDS, np.int64)
_TERMINATION_IDS = np.array(constants.TERMINATION_BODY_IDS, np.int64)
_G = features.STATE_DIM  # first goal column of an observation row


@kernels.jit
def _put_corners(o: np.ndarray, col: int, c: float, s: float, rp: np.ndarray, op: np.ndarray, oq: np.ndarray,
                 lo: np.ndarray, hi: np.ndarray) -> None:  # fmt: skip
    """Writes the 8 bounding-box corners relative to the root, in its heading frame, at o[col:col+24]."""
    for k in range(8):
        x, y, z = kernels.corner(op, oq, lo, hi, k)
        kernels.put_heading(o, col + 3 * k, c, s, x - rp[0], y - rp[1], z - rp[2])


@kernels.jit
def _put_point(o: np.ndarray, col: int, c: float, s: float, rp: np.ndarray, p: np.ndarray) -> None:
    kernels.put_heading(o, col, c, s, p[0] - rp[0], p[1] - rp[1], p[2] - rp[2])


@kernels.jit
def fallen_row(body_pos: np.ndarray, height: float, elapsed: int) -> bool:
    """Returns True when a termination body (not feet or hands) of body_pos [15, 3] is below `height` (m),
    from the second control step on."""
    if elapsed <= 1:
        return False
    for b in _TERMINATION_IDS:  # noqa: SIM110  (numba compiles loops, not generators)
        if body_pos[b, 2] < height:
            return True
    return False


@kernels.jit
def exploded_row(qvel: np.ndarray, limit: float) -> bool:
    """Returns True when some |qvel [D]| is above `limit` or not a number."""
    for k in range(qvel.shape[0]):  # noqa: SIM110  (numba compiles loops, not generators)
        if not abs(qvel[k]) <= limit:
            return True
    return False


@kernels.jit
def _goal_row(kind: int, o: np.ndarray, c: float, s: float, rp: np.ndarray, op: np.ndarray, oq: np.ndarray,
              oqv: np.ndarray, tg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:  # fmt: skip
    """Writes the task goal (layout in physhsi.features) at o[114:]."""
    _put_point(o, _G, c, s, rp, tg[0])
    if kind == LIE:
        _put_point(o, _G + 3, c, s, rp, tg[1])
        _put_corners(o, _G + 6, c, s, rp, op, oq, lo, hi)
        return
    _put_corners(o, _G + 3, c, s, rp, op, oq, lo, hi)
    if kind == CARRY:
        kernels.put_heading(o, _G + 27, c, s, oqv[0], oqv[1], oqv[2])
        ax, ay, az = kernels.quat_rotate(oq, oqv[3], oqv[4], oqv[5])
        kernels.put_heading(o, _G + 30, c, s, ax, ay, az)


@kernels.jit
def evaluate(
    kind: int,
    qpos: np.ndarray, qvel: np.ndarray, body_pos: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray,
    obj_qvel: np.ndarray, targets: np.ndarray, lo: np.ndarray, hi: np.ndarray, elapsed: np.ndarray,
    prev_qpos: np.ndarray, prev_obj_pos: np.ndarray, prev_obj_quat: np.ndarray,
    dt: float, speed: float, progress: float, threshold: float, height: float, limit: float,
    obs: np.ndarray, reward: np.ndarray, success: np.ndarray, failed: np.ndarray,
) -> None:  # fmt: skip
    """Fills, for every row i of a `RawBatch` (and the previous step's root / object pose): obs [M, Do]
    float32 (state ‖ goal, clipped to +-limit), reward [M] (task reward, dt s, speed m/s, progress weight),
    success [M] (sit / carry within `threshold` m, lie within LIE_SUCCESS), failed [M] (a fall below
    `height` m from step 2 on, or a humanoid velocity beyond tasks.MAX_SPEED or NaN)."""
    key, hands, box, prev_box = np.empty((4, 3)), np.empty((2, 3)), np.empty(3), np.empty(3)
    for i in range(qpos.shape[0]):
        o, rp, rq, tg = obs[i], qpos[i, 0:3], qpos[i, 3:7], targets[i]
        kernels.raw_state_row(o, qpos[i], qvel[i], body_pos[i], obj_pos[i], obj_quat[i], key)
        c, s = kernels.heading_cs(rq)
        _goal_row(kind, o, c, s, rp, obj_pos[i], obj_quat[i], obj_qvel[i], tg, lo[i], hi[i])
        for k in range(o.shape[0]):
            if o[k] > limit:
                o[k] = limit
            elif o[k] < -limit:
                o[k] = -limit
        prp = prev_qpos[i, 0:3]
        if kind == SIT:
            reward[i] = rewards.sit_row(rp, prp, rq, obj_pos[i], tg[0], dt, speed, progress)
            success[i] = rewards.within(rp, tg[0], threshold)
        elif kind == LIE:
            head = body_pos[i, _HEAD]
            reward[i] = rewards.lie_row(rp, prp, rq, head, obj_pos[i], tg[0], tg[1], dt, speed, progress)
            success[i] = rewards.within(rp, tg[0], LIE_SUCCESS) and rewards.within(head, tg[1], LIE_SUCCESS)
        else:
            box[0], box[1], box[2] = kernels.center_of(obj_pos[i], obj_quat[i], lo[i], hi[i])
            prev_box[0], prev_box[1], prev_box[2] = kernels.center_of(
                prev_obj_pos[i], prev_obj_quat[i], lo[i], hi[i]
            )
            for h in range(2):
                hands[h] = body_pos[i, _HANDS[h]]
            rest_z = 0.5 * (hi[i, 2] - lo[i, 2])
            reward[i] = rewards.carry_row(rp, prp, hands, box, prev_box, rest_z, tg[0], dt, speed)
            success[i] = rewards.within(box, tg[0], threshold)
        failed[i] = fallen_row(body_pos[i], height, elapsed[i]) or exploded_row(qvel[i], MAX_SPEED)


@kernels.jit
def fallen(body_pos: np.ndarray, height: float, elapsed: np.ndarray) -> np.ndarray:
    """Returns bool [M]: `fallen_row` of every row of body_pos [M, 15, 3], elapsed [M]."""
    out = np.zeros(body_pos.shape[0], np.bool_)
    for i in range(body_pos.shape[0]):
        out[i] = fallen_row(body_pos[i], height, elapsed[i])
    return out


@kernels.jit
def exploded(qvel: np.ndarray, limit: float) -> np.ndarray:
    """Returns bool [M]: `exploded_row` of every row of qvel [M, D]."""
    out = np.zeros(qvel.shape[0], np.bool_)
    for i in range(qvel.shape[0]):
        out[i] = exploded_row(qvel[i], limit)
    return out

"""THE state feature function s_t (114-D) and the per-task goal features g_t. Pure, batched over N
(the arithmetic is compiled row loops in `physhsi.kernels`; these functions validate and call them).

State s_t (paper section 4; AMP 105-D humanoid observation + object pose), float32 [N, 114]:

| slice            | dims | content                                                                     |
|------------------|------|-----------------------------------------------------------------------------|
| ROOT_HEIGHT      | 1    | root (pelvis) height z, m                                                   |
| ROOT_ROT         | 6    | root rotation tan-norm, HEADING frame (tilt only; see below)                |
| ROOT_LINVEL      | 3    | root linear velocity, heading frame, m/s                                    |
| ROOT_ANGVEL      | 3    | root angular velocity, heading frame, rad/s                                 |
| JOINT_ROT        | 52   | per joint in JOINTS order: sphere -> tan-norm of Rx@Ry@Rz (6), hinge -> angle |
| DOF_VEL          | 28   | DoF velocities, rad/s                                                       |
| KEY_POS          | 12   | right_hand, left_hand, right_foot, left_foot minus root, heading frame, m   |
| OBJ_POS          | 3    | object position minus root, heading frame, m                                |
| OBJ_ROT          | 6    | object rotation tan-norm, heading frame                                     |

The heading frame is the yaw-only frame of the root at the root position (x forward, z up).

Departure from the paper's text: the root rotation is expressed in the heading frame, as the public AMP
task code does (`localRootObs`), not in the world frame. In the world frame it encodes the absolute yaw,
which default resets draw uniformly while demo clips concentrate in a few headings, so the
discriminator could separate agent from demo by heading alone (issue 12 measured 63% of demo frames in
one 45-degree heading bin). Nothing in the task depends on absolute yaw: the goal is root-relative.

Goal features g_t (all positions are relative to the root and rotated into its heading frame, m):

| task           | dims | slices                                                                          |
|----------------|------|---------------------------------------------------------------------------------|
| sit            | 27   | [0:3] sit target (hip), [3:27] 8 object bounding-box corners                    |
| lie            | 30   | [0:3] hip target, [3:6] head target, [6:30] 8 bounding-box corners              |
| carry(_weights)| 33   | [0:3] box target, [3:27] 8 box corners, [27:30] box lin vel, [30:33] box ang vel |

Box corners are ordered by the bits (x, y, z) of the corner index: corner k uses hi[d] if bit d of k is set.
The discriminator observation of a transition is `amp_observation` of the last `H` states (oldest first).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import accumulate, pairwise

import numpy as np

from physhsi import kernels
from physhsi.errors import DataError


def _layout(start: int, *dims: int) -> list[slice]:
    """Returns the consecutive column slices of the given widths, the first beginning at `start`."""
    ends = list(accumulate(dims, initial=start))
    return [slice(a, b) for a, b in pairwise(ends)]


# The slices of the tables in the module docstring, from their widths.
ROOT_HEIGHT, ROOT_ROT, ROOT_LINVEL, ROOT_ANGVEL = _layout(0, 1, 6, 3, 3)
JOINT_ROT, DOF_VEL, KEY_POS, OBJ_POS, OBJ_ROT = _layout(ROOT_ANGVEL.stop, 52, 28, 12, 3, 6)
STATE_DIM = 114
HUMANOID_DIM = 105  # the character-only part, s[:105]

GOAL_DIMS: dict[str, int] = {"sit": 27, "lie": 30, "carry": 33, "carry_weights": 33}
SIT_TARGET, SIT_CORNERS = _layout(0, 3, 24)
LIE_HIP_TARGET, LIE_HEAD_TARGET, LIE_CORNERS = _layout(0, 3, 3, 24)
CARRY_TARGET, CARRY_CORNERS, CARRY_BOX_LINVEL, CARRY_BOX_ANGVEL = _layout(0, 3, 24, 3, 3)

# Every observation and discriminator feature is clipped to +-FEATURE_LIMIT by the vector env: a state
# that blew up numerically ends its episode (tasks.exploded), but its last transition is still recorded
# and must stay inside the learner's wire limits (service.max_abs_obs, 1e4).
FEATURE_LIMIT = 1000.0


def joint_rotation_features(dof_pos: np.ndarray) -> np.ndarray:
    """Returns the 52-D local joint encoding [N, 52] of hinge angles dof_pos [N, 28] (rad): per sphere
    joint the tan-norm of Rx @ Ry @ Rz of its three angles (6), per hinge the angle (1), in JOINTS order."""
    d = np.asarray(dof_pos, dtype=np.float64)
    out = np.empty((d.shape[0], 52))
    kernels.joint_features(out, d)
    return out


def to_heading_frame(root_pos: np.ndarray, root_quat: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Returns world points [N, K, 3] expressed relative to the root in its heading frame [N, K, 3] (m)."""
    pts = np.asarray(points, dtype=np.float64)
    out = np.empty((pts.shape[0], 3 * pts.shape[1]))
    kernels.heading_points(out, 0, np.asarray(root_pos, np.float64), np.asarray(root_quat, np.float64), pts)
    return out.reshape(pts.shape)


def box_corners(center: np.ndarray, quat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Returns world corners [N, 8, 3] of boxes [lo, hi] [N, 3] given in the frame (center [N,3], quat [N,4]);
    corner k takes hi[d] where bit d of k is set."""
    c, q, lo, hi = (np.asarray(a, dtype=np.float64) for a in (center, quat, lo, hi))
    out = np.empty((c.shape[0], 8, 3))
    kernels.box_corners(out, c, q, lo, hi)
    return out


def _batch(name: str, arr: np.ndarray, tail: tuple[int, ...], n: int | None) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.shape[1:] != tail or (n is not None and a.shape[0] != n):
        want = ["N", *tail]
        raise DataError(f"state_features '{name}': expected shape {want} (N={n}), got {list(a.shape)}")
    return a


def state_features(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    root_linvel: np.ndarray,
    root_angvel: np.ndarray,
    dof_pos: np.ndarray,
    dof_vel: np.ndarray,
    key_pos: np.ndarray,
    obj_pos: np.ndarray,
    obj_quat: np.ndarray,
) -> np.ndarray:
    """Returns the 114-D state s_t, float32 [N, 114] (slice table in the module docstring).

    Inputs (world frame, m, rad, s): root_pos [N,3], root_quat [N,4] wxyz, root_linvel [N,3],
    root_angvel [N,3], dof_pos [N,28], dof_vel [N,28], key_pos [N,4,3] (KEY_BODIES order),
    obj_pos [N,3], obj_quat [N,4]. Everything is seen from the heading frame: one 2-D rotation by -yaw.
    """
    root_pos = _batch("root_pos", root_pos, (3,), None)
    n = root_pos.shape[0]
    arrays = [
        root_pos,
        _batch("root_quat", root_quat, (4,), n),
        _batch("root_linvel", root_linvel, (3,), n),
        _batch("root_angvel", root_angvel, (3,), n),
        _batch("dof_pos", dof_pos, (28,), n),
        _batch("dof_vel", dof_vel, (28,), n),
        _batch("key_pos", key_pos, (4, 3), n),
        _batch("obj_pos", obj_pos, (3,), n),
        _batch("obj_quat", obj_quat, (4,), n),
    ]
    out = np.empty((n, STATE_DIM), dtype=np.float32)
    kernels.state_features(out, *arrays)
    return out


def amp_observation(history: np.ndarray) -> np.ndarray:
    """Returns the discriminator input [N, H*114] of states history [H, N, 114] ordered oldest first."""
    h = np.asarray(history)
    if h.ndim != 3 or h.shape[2] != STATE_DIM:
        raise DataError(f"amp_observation 'history': expected shape [H, N, {STATE_DIM}], got {list(h.shape)}")
    return np.ascontiguousarray(np.transpose(h, (1, 0, 2)).reshape(h.shape[1], -1))


def goal_features(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    targets: np.ndarray,
    corners: np.ndarray,
    velocities: Sequence[np.ndarray] = (),
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Returns the goal features g_t float32 [N, 3K + 24 + 3V] of any task (layout in the module
    docstring; written into `out` when given): the K world targets [N, K, 3] (sit: the sit target; lie:
    hip, head; carry: the box target) and the 8 bounding-box corners [N, 8, 3], relative to the root in
    its heading frame (m), then the V world velocities [N, 3] (carry: box linear m/s, angular rad/s) in
    the heading frame (no root offset)."""
    rp, rq = np.asarray(root_pos, np.float64), np.asarray(root_quat, np.float64)
    pts = np.asarray(targets, np.float64)
    col = 3 * (pts.shape[1] + 8)  # first velocity column
    if out is None:
        out = np.empty((len(rp), col + 3 * len(velocities)), dtype=np.float32)
    kernels.heading_points(out, 0, rp, rq, pts)
    kernels.heading_points(out, 3 * pts.shape[1], rp, rq, np.asarray(corners, np.float64))
    for k, vel in enumerate(velocities):
        kernels.heading_vectors(out, col + 3 * k, rq, np.asarray(vel, np.float64))
    return out

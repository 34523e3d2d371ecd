"""Importer for DeepMimic `.txt` motions (humanoid3d; JSON `{"Loop": ..., "Frames": [[44 floats], ...]}`).

Each frame is `dt, root_pos(3), root_rot(4), chest(4), neck(4), r_hip(4), r_knee(1), r_ankle(4),
r_shoulder(4), r_elbow(1), l_hip(4), l_knee(1), l_ankle(4), l_shoulder(4), l_elbow(1)`; quaternions wxyz,
y up, metres, the character's right = +z. The humanoid3d skeleton has the AMP humanoid's bone offsets, so
the rotations map directly after the change of basis (x, y, z) -> (x, -z, y) (our z up, left = +y):
every rotation R becomes M R M^T; knees and elbows (1 DoF about the source z) become -angle about our y.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.continuity import continuous_dofs, continuous_quats
from physhsi.motion.importers.retarget import put_on_floor

FRAME_SIZE = 44
_M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # DeepMimic (x, y, z) -> ours
# (our body, first column, 4 = quaternion / 1 = hinge about the source z) in frame order after root_rot
_LAYOUT = (
    ("torso", 8, 4), ("head", 12, 4), ("right_thigh", 16, 4), ("right_shin", 20, 1), ("right_foot", 21, 4),
    ("right_upper_arm", 25, 4), ("right_lower_arm", 29, 1), ("left_thigh", 30, 4), ("left_shin", 34, 1),
    ("left_foot", 35, 4), ("left_upper_arm", 39, 4), ("left_lower_arm", 43, 1),
)  # fmt: skip


def read_frames(path: str | Path) -> np.ndarray:
    """Returns the frame table [T, 44] of the DeepMimic file at `path`; DataError naming the file."""
    try:
        data = json.loads(Path(path).read_text())
        frames = np.asarray(data["Frames"], dtype=np.float64)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{path}: not a DeepMimic motion ({exc})") from exc
    if frames.ndim != 2 or frames.shape[1] != FRAME_SIZE or frames.shape[0] < 2:
        raise DataError(f"{path}: field 'Frames' has shape {list(frames.shape)}, expected [T>=2, 44]")
    if not np.isfinite(frames).all():
        raise DataError(f"{path}: field 'Frames' contains NaN/inf")
    return frames


def import_deepmimic(path: str | Path, name: str | None = None) -> MotionClip:
    """Returns our clip (feet on the floor, continuous DoFs clipped to the limits) of the DeepMimic motion
    at `path`, at 1 / dt frames per second (dt of the first frame)."""
    frames = read_frames(path)
    dt = float(frames[0, 0])
    if dt <= 0:
        raise DataError(f"{path}: frame 0 dt must be > 0, got {dt}")
    mq = geo.matrix_to_quat(_M)
    t = frames.shape[0]
    local = geo.quat_identity((t, constants.NUM_BODIES))
    for body, col, width in _LAYOUT:
        b = constants.BODY_INDEX[body]
        if width == 4:
            q = geo.quat_normalize(frames[:, col : col + 4])
            local[:, b] = geo.quat_mul(geo.quat_mul(mq, q), geo.quat_conj(mq))
        else:
            local[:, b] = geo.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), -frames[:, col])
    root = geo.quat_normalize(frames[:, 4:8])
    root_quat = continuous_quats(geo.quat_mul(geo.quat_mul(mq, root), geo.quat_conj(mq)))
    fps = 1.0 / dt
    fps = float(round(fps)) if abs(fps - round(fps)) < 0.01 else fps
    clip = MotionClip(
        name=name or Path(path).stem,
        fps=fps,
        root_pos=frames[:, 1:4] @ _M.T,
        root_quat=root_quat,
        dof_pos=continuous_dofs(local),
        source=str(path),
    )
    return put_on_floor(clip)

"""Left/right mirroring of motion clips (data augmentation, `motion.mirror`).

Reflecting a motion through the world x-z plane (y -> -y) gives another physically valid motion of the
same (left/right symmetric) humanoid: a right turn becomes a left turn, a step with the right foot one
with the left. For a rotation R the reflection M = diag(1, -1, 1) gives M R M: a quaternion (w, x, y, z)
becomes (w, -x, y, -z), and each 3-DoF joint's Euler triple Rx(a) Ry(b) Rz(c) becomes Rx(-a) Ry(b) Rz(-c)
on the opposite side's joint; single y hinges (elbows, knees) keep their angle. Object tracks and their
target points (object frame) are reflected the same way, so a seat stays under the mirrored hips.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from physhsi.humanoid import constants
from physhsi.motion.clip import MotionClip

MIRROR_SUFFIX = "_mirrored"


def _counterpart(name: str) -> str:
    if name.startswith("right_"):
        return "left_" + name[len("right_") :]
    if name.startswith("left_"):
        return "right_" + name[len("left_") :]
    return name


def dof_mirror() -> tuple[np.ndarray, np.ndarray]:
    """Returns (permutation [28], sign [28]): mirrored dof_pos = dof_pos[..., perm] * sign."""
    perm = np.array([constants.DOF_INDEX[_counterpart(n)] for n in constants.DOF_NAMES])
    sign = np.array([-1.0 if n.endswith(("_x", "_z")) else 1.0 for n in constants.DOF_NAMES])
    return perm, sign


def mirror_quat(q: np.ndarray) -> np.ndarray:
    """Returns the reflection M R M of rotations `q` [..., 4] (wxyz) through the x-z plane."""
    return q * np.array([1.0, -1.0, 1.0, -1.0])


def mirror_points(p: np.ndarray) -> np.ndarray:
    """Returns points or vectors `p` [..., 3] reflected through the x-z plane (y -> -y)."""
    return p * np.array([1.0, -1.0, 1.0])


def mirror_clip(clip: MotionClip) -> MotionClip:
    """Returns `clip` reflected left/right (named with MIRROR_SUFFIX), its object track included."""
    perm, sign = dof_mirror()
    obj = clip.obj
    if obj is not None:
        obj = replace(obj, pos=mirror_points(obj.pos), quat=mirror_quat(obj.quat),
                      targets=mirror_points(obj.targets))  # fmt: skip
    return replace(
        clip,
        name=clip.name + MIRROR_SUFFIX,
        root_pos=mirror_points(clip.root_pos),
        root_quat=mirror_quat(clip.root_quat),
        dof_pos=clip.dof_pos[:, perm] * sign,
        obj=obj,
    )

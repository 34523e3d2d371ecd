"""Importer for poselib `SkeletonMotion` `.npy` files (ASE / IsaacGymEnvs / InterScene / TokenHSI family).

The file is a pickled OrderedDict (loaded with `physhsi.safe_pickle`, never `np.load(allow_pickle=True)`)
holding local joint rotations xyzw [T, J, 4], the root translation [T, 3] (m, z up) and `fps` stored as
an int, a float or a 0-d numpy number. Clips already on the AMP humanoid skeleton (15 nodes named like our
bodies) map directly: each 3-DoF joint's local rotation becomes intrinsic xyz Euler angles, elbows and
knees their y angle. Other skeletons go through `retarget` with a joint mapping.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.continuity import continuous_dofs, continuous_quats
from physhsi.motion.importers.retarget import SourceMotion, retarget
from physhsi.safe_pickle import load_npy


def _tensor(d: dict[str, Any], key: str, src: str) -> np.ndarray:
    """Returns the array stored under `key` (poselib wraps tensors as {'arr': ..., 'context': ...})."""
    if key not in d:
        raise DataError(f"{src}: missing field '{key}'")
    v = d[key]
    arr = v.get("arr") if isinstance(v, dict) else v
    if not isinstance(arr, np.ndarray) or not np.issubdtype(arr.dtype, np.number):
        raise DataError(f"{src}: field '{key}' is not a numeric array")
    out = arr.astype(np.float64)
    if not np.isfinite(out).all():
        raise DataError(f"{src}: field '{key}' contains NaN/inf")
    return out


def _fps(d: dict[str, Any], src: str) -> float:
    """Returns the fps as float whatever numeric type poselib stored it as."""
    raw = d.get("fps")
    try:
        fps = float(np.asarray(raw).item())
    except (TypeError, ValueError):
        raise DataError(f"{src}: field 'fps' is not a number (got {raw!r})") from None
    if not np.isfinite(fps) or fps <= 0:
        raise DataError(f"{src}: field 'fps' must be > 0, got {fps}")
    return fps


def read_poselib(path: str | Path) -> SourceMotion:
    """Returns the poselib SkeletonMotion at `path` as a SourceMotion (rotations converted xyzw -> wxyz)."""
    src = str(path)
    d = load_npy(path)
    if not isinstance(d, dict):
        raise DataError(f"{src}: not a poselib motion (top level is {type(d).__name__}, expected a dict)")
    if d.get("__name__") != "SkeletonMotion":
        raise DataError(f"{src}: field '__name__' is {d.get('__name__')!r}, expected 'SkeletonMotion'")
    if not d.get("is_local", True):
        raise DataError(f"{src}: field 'is_local' is False; only local-rotation motions are supported")
    tree = d.get("skeleton_tree")
    if not isinstance(tree, dict):
        raise DataError(f"{src}: missing field 'skeleton_tree'")
    names = tuple(str(n) for n in tree.get("node_names", ()))
    parents = tuple(int(p) for p in _tensor(tree, "parent_indices", src))
    offsets = _tensor(tree, "local_translation", src)
    rot = _tensor(d, "rotation", src)
    root = _tensor(d, "root_translation", src)
    j = len(names)
    if rot.ndim != 3 or rot.shape[1:] != (j, 4):
        raise DataError(f"{src}: field 'rotation' has shape {list(rot.shape)}, expected [T, {j}, 4]")
    if root.shape != (rot.shape[0], 3):
        raise DataError(
            f"{src}: field 'root_translation' has shape {list(root.shape)}, expected [{rot.shape[0]}, 3]"
        )
    if len(parents) != j or offsets.shape != (j, 3):
        raise DataError(
            f"{src}: skeleton_tree parent_indices / local_translation do not match {j} node_names"
        )
    wxyz = geo.quat_normalize(rot[..., [3, 0, 1, 2]])
    return SourceMotion(names, parents, offsets, wxyz, root, _fps(d, src), src)


def import_poselib(
    path: str | Path, mapping: dict[str, str] | None = None, name: str | None = None
) -> MotionClip:
    """Returns our clip of the poselib motion at `path`. A skeleton with our 15 body names is converted
    directly (root trajectory kept exactly); any other needs `mapping` {our body: source node}."""
    src = read_poselib(path)
    name = name or Path(path).stem
    if mapping is None:
        if set(constants.BODY_NAMES) - set(src.names):
            raise DataError(
                f"{path}: skeleton is not the AMP humanoid ({len(src.names)} nodes); pass --mapping"
            )
        order = [src.names.index(b) for b in constants.BODY_NAMES]
        local = src.local_quat[:, order]
        return MotionClip(
            name=name,
            fps=src.fps,
            root_pos=src.root_pos,
            root_quat=continuous_quats(local[:, 0]),
            dof_pos=continuous_dofs(local),
            source=str(path),
        )
    return retarget(src, mapping, name)

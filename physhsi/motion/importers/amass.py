"""AMASS-style `.npz` importer (SMPL-H / SMPL-X body parameters).

Expected members: `poses` [T, >=66] axis-angle (rad) of the 22 SMPL body joints first (root orientation in
columns 0:3, then joints 1..21; SMPL-H's 30 hand joints follow and are ignored), `trans` [T, 3] (m, z-up
world, as AMASS stores it) and `mocap_framerate` (Hz; `mocap_frame_rate` also accepted).
The SMPL rest skeleton is y-up, facing +z, left = +x; joint offsets are those of the mean (neutral) body
shape, rounded to millimetres, since the shape-dependent regressor is not shipped here. Retargeting then
goes through `retarget` with the SMPL joint map (ours <- SMPL index, as the public InterPhys relatives).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.retarget import SourceMotion, retarget

SMPL_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)  # fmt: skip
SMPL_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
# Approximate rest joint positions of the neutral mean-shape SMPL body (m, SMPL frame: y up, +z forward).
SMPL_REST_JOINTS = np.array(
    [
        [-0.002, -0.223, 0.028], [0.070, -0.314, 0.024], [-0.068, -0.315, 0.021], [-0.003, -0.104, 0.001],
        [0.104, -0.697, 0.036], [-0.106, -0.696, 0.036], [0.005, 0.029, 0.028], [0.087, -1.100, -0.015],
        [-0.089, -1.095, -0.014], [0.002, 0.085, 0.029], [0.120, -1.155, 0.120], [-0.120, -1.155, 0.120],
        [-0.014, 0.295, 0.007], [0.072, 0.209, 0.014], [-0.083, 0.206, 0.009], [0.010, 0.365, 0.048],
        [0.172, 0.230, -0.017], [-0.175, 0.226, -0.014], [0.434, 0.217, -0.039], [-0.433, 0.213, -0.040],
        [0.685, 0.222, -0.044], [-0.687, 0.221, -0.046],
    ]
)  # fmt: skip
# ours <- SMPL joint (pelvis, torso, head, r arm x3, l arm x3, r leg x3, l leg x3)
SMPL_MAPPING: dict[str, str] = {
    "pelvis": "pelvis", "torso": "spine2", "head": "neck",
    "right_upper_arm": "right_shoulder", "right_lower_arm": "right_elbow", "right_hand": "right_wrist",
    "left_upper_arm": "left_shoulder", "left_lower_arm": "left_elbow", "left_hand": "left_wrist",
    "right_thigh": "right_hip", "right_shin": "right_knee", "right_foot": "right_ankle",
    "left_thigh": "left_hip", "left_shin": "left_knee", "left_foot": "left_ankle",
}  # fmt: skip
_Y_UP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # SMPL (x, y, z) -> our (y, z, x)


def read_amass(path: str | Path) -> SourceMotion:
    """Returns the AMASS-style file at `path` as a z-up SourceMotion of the 22 SMPL body joints."""
    src = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise DataError(f"{src}: not a readable AMASS .npz ({exc})") from exc
    for key in ("poses", "trans"):
        if key not in data:
            raise DataError(f"{src}: missing field '{key}'")
    fps_key = next((k for k in ("mocap_framerate", "mocap_frame_rate") if k in data), None)
    if fps_key is None:
        raise DataError(f"{src}: missing field 'mocap_framerate'")
    poses, trans = data["poses"].astype(np.float64), data["trans"].astype(np.float64)
    fps = float(np.asarray(data[fps_key]).reshape(-1)[0])
    if poses.ndim != 2 or poses.shape[1] < 66:
        raise DataError(f"{src}: field 'poses' has shape {list(poses.shape)}, expected [T, >=66]")
    if trans.shape != (poses.shape[0], 3):
        raise DataError(f"{src}: field 'trans' has shape {list(trans.shape)}, expected [{poses.shape[0]}, 3]")
    for key, arr in (("poses", poses), ("trans", trans)):
        if not np.isfinite(arr).all():
            raise DataError(f"{src}: field '{key}' contains NaN/inf")
    if not np.isfinite(fps) or fps <= 0:
        raise DataError(f"{src}: field '{fps_key}' must be > 0, got {fps}")
    aa = poses[:, :66].reshape(-1, 22, 3)
    smpl_local = geo.exp_map_to_quat(aa)  # [T, 22, 4] body-frame local rotations; root: SMPL body -> world
    m = geo.matrix_to_quat(_Y_UP)
    # Change of basis so the rest skeleton is z-up / left = +y: locals L -> M L M^-1, root R -> R M^-1.
    local = geo.quat_mul(geo.quat_mul(m, smpl_local), geo.quat_conj(m))
    local[:, 0] = geo.quat_mul(smpl_local[:, 0], geo.quat_conj(m))
    rest = SMPL_REST_JOINTS @ _Y_UP.T
    offsets = np.zeros_like(rest)
    for j in range(1, len(SMPL_NAMES)):
        offsets[j] = rest[j] - rest[SMPL_PARENTS[j]]
    # SMPL places the pelvis joint at trans + R_root J_pelvis (J in the body frame).
    root_pos = trans + geo.quat_rotate(smpl_local[:, 0], SMPL_REST_JOINTS[0])
    return SourceMotion(SMPL_NAMES, SMPL_PARENTS, offsets, local, root_pos, fps, src)


def import_amass(
    path: str | Path, mapping: dict[str, str] | None = None, name: str | None = None
) -> MotionClip:
    """Returns our retargeted clip of the AMASS-style file at `path` (SMPL joint map unless `mapping`)."""
    return retarget(read_amass(path), mapping or SMPL_MAPPING, name or Path(path).stem)

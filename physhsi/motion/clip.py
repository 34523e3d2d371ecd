"""The physhsi motion clip: one `.npz` file per clip, validated on load.

Format version 1 (see also docs/motion-format.md). All arrays are little-endian numeric `.npz` members, the
strings are 0-d unicode arrays, so files load with `allow_pickle=False`. World frame: z up, metres, radians.

| member | shape / type | meaning |
|---|---|---|
| `format_version` | int, 0-d | 1 |
| `name`, `source` | str, 0-d | clip name; where it came from (file path, "synth:<generator>", ...) |
| `fps` | float, 0-d | frames per second, > 0 |
| `root_pos` | [T, 3] | pelvis (root body) position, world frame, m |
| `root_quat` | [T, 4] | pelvis orientation, world frame, unit quaternion **wxyz** |
| `dof_pos` | [T, 28] | hinge angles in `physhsi.humanoid.constants.DOF_NAMES` order, rad |
| `object_category` | str, 0-d | optional: 'chair', 'sofa', 'bed', 'box', ... (all `object_*` present or none) |
| `object_dims` | [3] | optional: object extents along its own x, y, z axes, m |
| `object_pos` | [T, 3] | optional: object frame origin, world frame, m |
| `object_quat` | [T, 4] | optional: object orientation, world frame, wxyz |
| `object_targets` | [K, 3] | optional: interaction target points in the object frame, m (seat centre, ...) |
| `object_target_names` | [K] str | optional: names of those targets |

T >= 2. Velocities, body positions and features are NOT stored: `physhsi.motion.library` derives them with
the same forward kinematics and feature function the environment uses, so demo features cannot drift from
the simulator's. The object frame: origin on the floor under the object's footprint centre, +x its front
(the side a character sits down from / picks it up from), z up.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from physhsi.errors import DataError

FORMAT_VERSION = 1
NUM_DOFS = 28  # the AMP humanoid's hinge count; equals len(physhsi.humanoid.constants.DOF_NAMES)
QUAT_TOLERANCE = 1e-3  # | |q| - 1 | allowed before a quaternion counts as non-unit


@dataclass(frozen=True)
class ObjectTrack:
    """The object a clip interacts with: category, size, world trajectory and target points.

    `pos` [T, 3] and `quat` [T, 4] (wxyz) are world-frame, `dims` [3] are its extents (m) and `targets`
    [K, 3] are points in the object frame."""

    category: str
    dims: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    target_names: tuple[str, ...] = ()

    def target(self, name: str) -> np.ndarray:
        """Returns the object-frame target point called `name`, [3] m."""
        if name not in self.target_names:
            raise KeyError(f"object {self.category} has no target {name!r} (has {list(self.target_names)})")
        return self.targets[self.target_names.index(name)]


@dataclass(frozen=True)
class MotionClip:
    """One kinematic motion: root trajectory and hinge angles at `fps`, plus an optional object track."""

    name: str
    fps: float
    root_pos: np.ndarray  # [T, 3] m, world
    root_quat: np.ndarray  # [T, 4] wxyz, world
    dof_pos: np.ndarray  # [T, 28] rad
    source: str = ""
    obj: ObjectTrack | None = None

    @property
    def num_frames(self) -> int:
        """Returns T, the number of frames."""
        return int(self.root_pos.shape[0])

    @property
    def duration(self) -> float:
        """Returns the clip length in seconds, (T - 1) / fps."""
        return (self.num_frames - 1) / self.fps

    def sliced(self, start: int, stop: int) -> MotionClip:
        """Returns the clip restricted to frames [start, stop) (object track included)."""
        obj = self.obj
        if obj is not None:
            obj = replace(obj, pos=obj.pos[start:stop], quat=obj.quat[start:stop])
        return replace(
            self,
            root_pos=self.root_pos[start:stop],
            root_quat=self.root_quat[start:stop],
            dof_pos=self.dof_pos[start:stop],
            obj=obj,
        )


def save_clip(clip: MotionClip, path: str | Path, dtype: type = np.float64) -> Path:
    """Validates `clip` and writes it to `path` (a `.npz`, float arrays as `dtype`: float64 or float32;
    `load_clip` reads either as float64); returns the path written."""
    path = Path(path)
    validate_clip(clip, str(path))
    members: dict[str, np.ndarray] = {
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "name": np.array(clip.name),
        "source": np.array(clip.source),
        "fps": np.array(float(clip.fps)),
        "root_pos": np.asarray(clip.root_pos, dtype=dtype),
        "root_quat": np.asarray(clip.root_quat, dtype=dtype),
        "dof_pos": np.asarray(clip.dof_pos, dtype=dtype),
    }
    if clip.obj is not None:
        members.update(
            object_category=np.array(clip.obj.category),
            object_dims=np.asarray(clip.obj.dims, dtype=dtype),
            object_pos=np.asarray(clip.obj.pos, dtype=dtype),
            object_quat=np.asarray(clip.obj.quat, dtype=dtype),
            object_targets=np.asarray(clip.obj.targets, dtype=dtype).reshape(-1, 3),
            object_target_names=np.array(list(clip.obj.target_names), dtype=str),
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **members)  # type: ignore[arg-type]
    tmp.replace(path)
    return path


def load_clip(path: str | Path) -> MotionClip:
    """Returns the validated clip stored at `path`; raises DataError naming the file and the bad field."""
    path = Path(path)
    src = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise DataError(f"{src}: no such motion clip") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise DataError(f"{src}: not a readable .npz motion clip ({exc})") from exc
    for key in ("format_version", "fps", "root_pos", "root_quat", "dof_pos"):
        if key not in data:
            raise DataError(f"{src}: missing field '{key}'")
    version = int(_scalar(data, "format_version", src))
    if version != FORMAT_VERSION:
        raise DataError(f"{src}: field 'format_version' is {version}, this physhsi reads {FORMAT_VERSION}")
    obj = _load_object(data, src)
    clip = MotionClip(
        name=str(data["name"]) if "name" in data else path.stem,
        source=str(data["source"]) if "source" in data else "",
        fps=float(_scalar(data, "fps", src)),
        root_pos=_float_array(data, "root_pos", src),
        root_quat=_float_array(data, "root_quat", src),
        dof_pos=_float_array(data, "dof_pos", src),
        obj=obj,
    )
    validate_clip(clip, src)
    return clip


def validate_clip(clip: MotionClip, src: str = "<clip>") -> None:
    """Raises DataError naming `src` and the field if any array has a wrong shape, NaN/inf, a non-unit
    quaternion, or fps <= 0; returns None when the clip is valid."""
    if not np.isfinite(clip.fps) or clip.fps <= 0:
        raise DataError(f"{src}: field 'fps' must be > 0, got {clip.fps}")
    t = int(np.shape(clip.root_pos)[0]) if np.ndim(clip.root_pos) else 0
    if t < 2:
        raise DataError(
            f"{src}: field 'root_pos' needs at least 2 frames, has shape {np.shape(clip.root_pos)}"
        )
    _check("root_pos", clip.root_pos, (t, 3), src)
    _check("root_quat", clip.root_quat, (t, 4), src, quat=True)
    _check("dof_pos", clip.dof_pos, (t, NUM_DOFS), src)
    obj = clip.obj
    if obj is None:
        return
    if not obj.category:
        raise DataError(f"{src}: field 'object_category' is empty")
    _check("object_dims", obj.dims, (3,), src)
    if np.any(np.asarray(obj.dims) <= 0):
        raise DataError(f"{src}: field 'object_dims' must be positive, got {np.asarray(obj.dims).tolist()}")
    _check("object_pos", obj.pos, (t, 3), src)
    _check("object_quat", obj.quat, (t, 4), src, quat=True)
    k = int(np.shape(obj.targets)[0])
    _check("object_targets", obj.targets, (k, 3), src)
    if len(obj.target_names) not in (0, k):
        raise DataError(
            f"{src}: field 'object_target_names' has {len(obj.target_names)} names for {k} targets"
        )


def _check(name: str, arr: np.ndarray, shape: tuple[int, ...], src: str, quat: bool = False) -> None:
    a = np.asarray(arr)
    if a.shape != shape:
        raise DataError(f"{src}: field '{name}' has shape {list(a.shape)}, expected {list(shape)}")
    if not np.issubdtype(a.dtype, np.number):
        raise DataError(f"{src}: field '{name}' has dtype {a.dtype}, expected a float array")
    bad = ~np.isfinite(a)
    if bad.any():
        first = np.argwhere(bad)[0].tolist()
        raise DataError(f"{src}: field '{name}' contains NaN/inf (first at index {first})")
    if quat:
        err = np.abs(np.linalg.norm(a, axis=-1) - 1.0)
        if (err > QUAT_TOLERANCE).any():
            frame = int(np.argmax(err))
            raise DataError(
                f"{src}: field '{name}' has a non-unit quaternion at frame {frame} (|q| - 1 = {err[frame]:.3g})"
            )


def _scalar(data: dict[str, np.ndarray], key: str, src: str) -> float:
    arr = data[key]
    if arr.shape != () or not np.issubdtype(arr.dtype, np.number):
        raise DataError(
            f"{src}: field '{key}' must be a numeric scalar, got shape {list(arr.shape)} {arr.dtype}"
        )
    return float(arr)


def _float_array(data: dict[str, np.ndarray], key: str, src: str) -> np.ndarray:
    arr = data[key]
    if not np.issubdtype(arr.dtype, np.number):
        raise DataError(f"{src}: field '{key}' has dtype {arr.dtype}, expected a float array")
    return arr.astype(np.float64)


def _load_object(data: dict[str, np.ndarray], src: str) -> ObjectTrack | None:
    keys = ("object_category", "object_dims", "object_pos", "object_quat")
    present = [k for k in keys if k in data]
    if not present:
        return None
    missing = [k for k in keys if k not in data]
    if missing:
        raise DataError(f"{src}: object fields must all be present; missing field '{missing[0]}'")
    targets = _float_array(data, "object_targets", src) if "object_targets" in data else np.zeros((0, 3))
    names = tuple(str(n) for n in data["object_target_names"]) if "object_target_names" in data else ()
    return ObjectTrack(
        category=str(data["object_category"]),
        dims=_float_array(data, "object_dims", src),
        pos=_float_array(data, "object_pos", src),
        quat=_float_array(data, "object_quat", src),
        targets=targets.reshape(-1, 3) if targets.size else np.zeros((0, 3)),
        target_names=names,
    )

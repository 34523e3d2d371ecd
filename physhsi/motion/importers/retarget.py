"""Retargeting a source skeleton's motion onto the AMP humanoid.

Importers parse a file into a `SourceMotion`: a joint tree in a z-up world (metres) whose rest pose (all
local rotations identity) has the same axes as ours (z up, left = +y). `retarget` then

1. aligns rest poses: for every mapped body b it finds the rotation A_b taking our rest bone direction
   (towards its mapped child) onto the source's (the pelvis from its hip line and up vector, the up
   vector towards the torso or, when that bone has zero length, the head; bodies whose bone has zero
   length and leaves copy their parent's), so T-pose and arms-down sources both work;
2. copies rotations through that alignment: our world rotation G_b(t) = S_b(t) S_b(rest)^-1 A_b, with S the
   source world rotation of the mapped joint; local rotations follow from the parents and become DoFs;
3. scales the root translation by leg length (ours / source's) and puts the clip back on the floor.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion import skeleton
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.continuity import continuous_dofs, continuous_quats, smooth

FLOOR_CLEARANCE = 0.0  # m, lowest foot-box corner height after `put_on_floor`


@dataclass(frozen=True)
class SourceMotion:
    """A parsed source animation: `names` [J], `parents` [J] (root first, parents[j] < j), `offsets`
    [J, 3] rest offsets in the parent frame (m), `local_quat` [T, J, 4] wxyz (root entry = world rotation),
    `root_pos` [T, 3] world (m, z up), `fps` (Hz) and `source` (file path)."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    local_quat: np.ndarray
    root_pos: np.ndarray
    fps: float
    source: str

    def index(self, name: str, where: str = "mapping") -> int:
        """Returns the joint index of `name`; DataError naming `where` when the source has no such joint."""
        if name not in self.names:
            raise DataError(f"{where}: unknown source joint '{name}' (not in {self.source})")
        return self.names.index(name)

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns world joint positions [T, J, 3] and rotations [T, J, 4]."""
        return skeleton.chain_fk(
            self.root_pos, self.local_quat[:, 0], self.local_quat, self.offsets, self.parents
        )

    def rest_world(self) -> np.ndarray:
        """Returns rest-pose joint positions [J, 3] with the root at the origin."""
        ident = geo.quat_identity((len(self.names),))
        return skeleton.chain_fk(np.zeros(3), ident[0], ident, self.offsets, self.parents)[0]


def load_mapping(path: str | Path) -> dict[str, str]:
    """Returns a joint mapping {our body name: source joint name} read from a JSON or YAML file, either
    flat or under a `joint_mapping` key (source -> ours, as poselib's retarget configs) or `bodies` key
    (ours -> source). Raises DataError naming the file and an unknown body name."""
    path = Path(path)
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise DataError(f"{path}: cannot read joint mapping ({exc})") from exc
    if not isinstance(data, dict):
        raise DataError(f"{path}: a joint mapping must be a mapping, got {type(data).__name__}")
    if "joint_mapping" in data:
        raw = {str(v): str(k) for k, v in dict(data["joint_mapping"]).items()}
    else:
        raw = {str(k): str(v) for k, v in dict(data.get("bodies", data)).items()}
    return validate_mapping(raw, str(path))


def validate_mapping(mapping: dict[str, str], where: str) -> dict[str, str]:
    """Returns `mapping` if every key is one of our body names and the pelvis is mapped; else DataError."""
    for body in mapping:
        if body not in constants.BODY_INDEX:
            raise DataError(
                f"{where}: unknown joint name '{body}' (our bodies: {', '.join(constants.BODY_NAMES)})"
            )
    if "pelvis" not in mapping:
        raise DataError(f"{where}: the mapping must map 'pelvis' to the source root")
    return dict(mapping)


def _arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Returns the shortest-arc quaternion [4] rotating direction a [3] onto direction b [3]."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    c = np.cross(a, b)
    d = float(np.dot(a, b))
    if d < -0.999999:  # opposite: any perpendicular axis
        axis = np.cross(a, [1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.cross(a, [0.0, 1.0, 0.0])
        return geo.quat_from_axis_angle(axis / np.linalg.norm(axis), np.array(np.pi))
    return geo.quat_normalize(np.array([1.0 + d, *c]))


MIN_BONE = 1e-6  # m, rest bones shorter than this have no direction
_UP_BODIES = ("torso", "head", "left_upper_arm", "right_upper_arm")  # pelvis up: first non-zero bone


def _frame(x: np.ndarray, z: np.ndarray) -> np.ndarray | None:
    """Returns the rotation matrix [3, 3] whose columns are (x', y', z) built from a z axis and a roughly
    perpendicular x direction (Gram-Schmidt), or None when z or the part of x normal to it is shorter
    than MIN_BONE (no frame)."""
    if np.linalg.norm(z) < MIN_BONE:
        return None
    z = z / np.linalg.norm(z)
    x = x - np.dot(x, z) * z
    if np.linalg.norm(x) < MIN_BONE:
        return None
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=-1)


def _pelvis_alignment(rest: np.ndarray, ours: np.ndarray, idx: dict[str, int]) -> np.ndarray:
    """Returns the pelvis alignment quaternion [4] (world, wxyz) from rest joint positions (source `rest`
    [J, 3] and our bodies `ours` [15, 3], m, z up): left = right thigh -> left thigh, up = pelvis -> the
    first of `_UP_BODIES` whose source bone is not zero-length (a `Spine` on the hips is walked past).
    Identity when the thighs or every up bone are missing or degenerate."""
    if not {"left_thigh", "right_thigh"} <= idx.keys():
        return geo.quat_identity()
    src_left = np.cross(rest[idx["left_thigh"]] - rest[idx["right_thigh"]], [0, 0, 1.0])
    our_left = np.cross(
        ours[constants.BODY_INDEX["left_thigh"]] - ours[constants.BODY_INDEX["right_thigh"]], [0, 0, 1.0]
    )
    for body in (b for b in _UP_BODIES if b in idx):
        src_f = _frame(src_left, rest[idx[body]] - rest[idx["pelvis"]])
        our_f = _frame(our_left, ours[constants.BODY_INDEX[body]] - ours[0])
        if src_f is not None and our_f is not None:
            return geo.matrix_to_quat(src_f @ our_f.T)
    return geo.quat_identity()


def _alignments(src: SourceMotion, mapping: dict[str, str]) -> np.ndarray:
    """Returns A [15, 4]: for each of our bodies, the world rotation of its rest frame that makes its
    bone point like the source's rest bone (identity-parented chain not required)."""
    rest = src.rest_world()
    ours = skeleton.fk(np.zeros(3), geo.quat_identity(), np.zeros(constants.NUM_DOFS))[0]
    idx = {b: src.index(s, "mapping") for b, s in mapping.items()}
    out = geo.quat_identity((constants.NUM_BODIES,))
    out[0] = _pelvis_alignment(rest, ours, idx)
    for b in range(1, constants.NUM_BODIES):
        name = constants.BODY_NAMES[b]
        kids = [
            k
            for k in range(constants.NUM_BODIES)
            if constants.PARENTS[k] == b and constants.BODY_NAMES[k] in idx
        ]
        if name in idx and kids:
            k = kids[0]
            src_dir = rest[idx[constants.BODY_NAMES[k]]] - rest[idx[name]]
            our_dir = ours[k] - ours[b]
            if np.linalg.norm(src_dir) > MIN_BONE:
                out[b] = _arc(our_dir, src_dir)
                continue
        out[b] = out[
            constants.PARENTS[b]
        ]  # leaves (hands, feet, head) and unmapped bodies follow their parent
    return out


def leg_length(positions: np.ndarray, hip: int, knee: int, ankle: int) -> float:
    """Returns |hip - knee| + |knee - ankle| (m) of rest positions [J, 3]."""
    return float(
        np.linalg.norm(positions[hip] - positions[knee]) + np.linalg.norm(positions[knee] - positions[ankle])
    )


def retarget(src: SourceMotion, mapping: dict[str, str], name: str) -> MotionClip:
    """Returns our clip (on the floor, DoFs clipped to the joint limits) of the source motion under
    `mapping` {our body: source joint}."""
    mapping = validate_mapping(mapping, "mapping")
    align = _alignments(src, mapping)
    s_pos, s_rot = src.world()
    s_rest_rot = skeleton.chain_fk(
        np.zeros(3), geo.quat_identity(), geo.quat_identity((len(src.names),)), src.offsets, src.parents
    )[1]
    t = src.root_pos.shape[0]
    glob = np.zeros((t, constants.NUM_BODIES, 4))
    for b, body in enumerate(constants.BODY_NAMES):
        if body in mapping:
            j = src.index(mapping[body])
            delta = geo.quat_mul(s_rot[:, j], geo.quat_conj(s_rest_rot[j]))
            glob[:, b] = geo.quat_mul(delta, align[b])
        else:  # unmapped: keep the parent's world rotation (zero local rotation)
            glob[:, b] = glob[:, constants.PARENTS[b]] if b else geo.quat_identity((t,))
    local = glob.copy()
    for b in range(1, constants.NUM_BODIES):
        local[:, b] = geo.quat_mul(geo.quat_conj(glob[:, constants.PARENTS[b]]), glob[:, b])
    dof = np.clip(
        smooth(continuous_dofs(local, clip_limits=False), src.fps), constants.DOF_LOWER, constants.DOF_UPPER
    )
    root_pos = s_pos[:, src.index(mapping["pelvis"])]
    scale = _leg_ratio(src, mapping)
    clip = MotionClip(
        name=name,
        fps=src.fps,
        root_pos=root_pos * scale,
        root_quat=continuous_quats(glob[:, 0]),
        dof_pos=dof,
        source=src.source,
    )
    return put_on_floor(clip)


def _leg_ratio(src: SourceMotion, mapping: dict[str, str]) -> float:
    """Returns our leg length / the source's (both legs averaged), or 1 if the legs are not mapped."""
    ours = skeleton.fk(np.zeros(3), geo.quat_identity(), np.zeros(constants.NUM_DOFS))[0]
    rest = src.rest_world()
    ratios = []
    for side in ("left", "right"):
        names = [f"{side}_thigh", f"{side}_shin", f"{side}_foot"]
        if all(n in mapping for n in names):
            s = leg_length(rest, *[src.index(mapping[n]) for n in names])
            o = leg_length(ours, *[constants.BODY_INDEX[n] for n in names])
            if s > 1e-6:
                ratios.append(o / s)
    return float(np.mean(ratios)) if ratios else 1.0


def put_on_floor(clip: MotionClip, quantile: float = 0.05) -> MotionClip:
    """Returns `clip` shifted vertically so that its feet rest on the floor: the `quantile` of the per-frame
    lowest foot-box corner becomes FLOOR_CLEARANCE (robust to jumps and single bad frames)."""
    pos, quat = skeleton.fk(clip.root_pos, clip.root_quat, clip.dof_pos)
    low = skeleton.foot_sole_z(pos, quat).min(axis=-1)
    shift = FLOOR_CLEARANCE - float(np.quantile(low, quantile))
    root = clip.root_pos.copy()
    root[:, 2] += shift
    return replace(clip, root_pos=root)

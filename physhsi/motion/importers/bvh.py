"""BVH importer: parse the hierarchy and frames, convert to a z-up SourceMotion, retarget with a mapping.

Rotation channels compose in the order listed (`Zrotation Yrotation Xrotation` = Rz @ Ry @ Rx, degrees).
Position channels replace the joint offset. `up_axis='y'` (BVH default, CMU) maps source (x, y, z) to our
(y, z, x): up becomes z, the CMU left (+x) becomes our +y. `scale` converts file units to metres ('auto'
guesses metres, centimetres or CMU units 0.056444 from the leg length). cgspeed CMU conversions start with
a T-pose reference frame whose rotations are all integers; `drop_tpose='auto'` removes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.retarget import SourceMotion, leg_length, retarget

CMU_SCALE = 0.056444  # CMU / cgspeed BVH units -> metres (poselib retarget_cmu_to_amp.json)
# {our body: source joint} for the two CMU BVH namings (cgspeed conversions and the bvh11/Acclaim one).
CMU_CGSPEED = {
    "pelvis": "Hips", "torso": "Spine1", "head": "Head",
    "right_upper_arm": "RightArm", "right_lower_arm": "RightForeArm", "right_hand": "RightHand",
    "left_upper_arm": "LeftArm", "left_lower_arm": "LeftForeArm", "left_hand": "LeftHand",
    "right_thigh": "RightUpLeg", "right_shin": "RightLeg", "right_foot": "RightFoot",
    "left_thigh": "LeftUpLeg", "left_shin": "LeftLeg", "left_foot": "LeftFoot",
}  # fmt: skip
CMU_ACCLAIM = {
    "pelvis": "Hips", "torso": "Chest2", "head": "Head",
    "right_upper_arm": "RightShoulder", "right_lower_arm": "RightElbow", "right_hand": "RightWrist",
    "left_upper_arm": "LeftShoulder", "left_lower_arm": "LeftElbow", "left_hand": "LeftWrist",
    "right_thigh": "RightHip", "right_shin": "RightKnee", "right_foot": "RightAnkle",
    "left_thigh": "LeftHip", "left_shin": "LeftKnee", "left_foot": "LeftAnkle",
}  # fmt: skip
PRESETS: dict[str, dict[str, str]] = {"cmu": CMU_CGSPEED, "cmu_acclaim": CMU_ACCLAIM}
_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
_Y_UP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (x, y, z) -> (y, z, x)


@dataclass(frozen=True)
class BvhData:
    """Raw BVH content: joint `names`, `parents`, `offsets` [J, 3] (file units), `channels` per joint,
    `frames` [T, C] channel values, `frame_time` (s)."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    frames: np.ndarray
    frame_time: float


def parse_bvh(path: str | Path) -> BvhData:
    """Returns the parsed BVH file at `path`; DataError naming the file and line on malformed input."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read BVH ({exc})") from exc
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    stack: list[int] = []
    in_end = 0  # depth counter inside "End Site" blocks, which carry no channels
    i = 0
    try:
        while i < len(lines):
            tok = lines[i].split()
            i += 1
            if not tok or tok[0] == "HIERARCHY":
                continue
            if tok[0] in ("ROOT", "JOINT"):
                names.append(tok[1] if len(tok) > 1 else f"joint{len(names)}")
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append(())
                stack.append(len(names) - 1)
            elif tok[0] == "End":
                in_end += 1
            elif tok[0] == "OFFSET" and not in_end:
                offsets[stack[-1]] = [float(v) for v in tok[1:4]]
            elif tok[0] == "CHANNELS" and not in_end:
                channels[stack[-1]] = tuple(tok[2 : 2 + int(tok[1])])
            elif tok[0] == "}":
                if in_end:
                    in_end -= 1
                else:
                    stack.pop()
            elif tok[0] == "MOTION":
                break
        n_frames = int(lines[i].split(":")[1])
        frame_time = float(lines[i + 1].split(":")[1])
        rows = [ln.split() for ln in lines[i + 2 : i + 2 + n_frames] if ln.strip()]
        frames = np.array(rows, dtype=np.float64)
    except (IndexError, ValueError) as exc:
        raise DataError(f"{path}: malformed BVH near line {i + 1} ({exc})") from exc
    n_chan = sum(len(c) for c in channels)
    if not names or frames.ndim != 2 or frames.shape != (n_frames, n_chan):
        raise DataError(
            f"{path}: field 'MOTION' has {frames.shape} values, expected {n_frames} x {n_chan} channels"
        )
    if frame_time <= 0:
        raise DataError(f"{path}: field 'Frame Time' must be > 0, got {frame_time}")
    return BvhData(tuple(names), tuple(parents), np.array(offsets), tuple(channels), frames, frame_time)


def _is_tpose_frame(bvh: BvhData) -> bool:
    """Returns True when frame 0 looks like a cgspeed reference pose: all rotation values are integers."""
    col = 0
    vals = []
    for ch in bvh.channels:
        for c in ch:
            if c.endswith("rotation"):
                vals.append(bvh.frames[0, col])
            col += 1
    v = np.array(vals)
    return (
        bvh.frames.shape[0] > 2
        and bool(np.all(v == np.round(v)))
        and not np.allclose(bvh.frames[0], bvh.frames[1])
    )


def _guess_scale(bvh: BvhData, mapping: dict[str, str]) -> float:
    """Returns file units -> metres from the left leg length (about 0.85 m for an adult)."""
    ident = geo.quat_identity((len(bvh.names),))
    from physhsi.motion.skeleton import chain_fk

    rest = chain_fk(np.zeros(3), ident[0], ident, bvh.offsets, bvh.parents)[0]
    idx = [
        bvh.names.index(mapping[b])
        for b in ("left_thigh", "left_shin", "left_foot")
        if mapping.get(b) in bvh.names
    ]
    if len(idx) != 3:
        return 1.0
    leg = leg_length(rest, *idx)
    for scale in (1.0, 0.01, CMU_SCALE, 0.001):
        if 0.5 <= leg * scale <= 1.3:
            return scale
    raise DataError(f"cannot guess the BVH unit scale from a leg length of {leg:.3g} units; pass --scale")


def to_source(
    bvh: BvhData, source: str, scale: float, up_axis: str = "y", drop_tpose: bool = False
) -> SourceMotion:
    """Returns the BVH motion as a z-up SourceMotion in metres (optionally without frame 0)."""
    if up_axis not in ("y", "z"):
        raise DataError(f"{source}: up axis must be 'y' or 'z', got {up_axis!r}")
    m = _Y_UP if up_axis == "y" else np.eye(3)
    mq = geo.matrix_to_quat(m)
    frames = bvh.frames[1:] if drop_tpose else bvh.frames
    t, j = frames.shape[0], len(bvh.names)
    local = geo.quat_identity((t, j))
    offsets = bvh.offsets * scale
    root_pos = np.zeros((t, 3))
    col = 0
    for k, ch in enumerate(bvh.channels):
        for c in ch:
            v = frames[:, col]
            col += 1
            if c.endswith("rotation"):
                q = geo.quat_from_axis_angle(_AXES[c[0].upper()], np.deg2rad(v))
                local[:, k] = geo.quat_mul(local[:, k], q)
            elif c.endswith("position") and k == 0:
                root_pos[:, "XYZ".index(c[0].upper())] = v * scale
    root_pos = root_pos @ m.T + offsets[0] @ m.T
    # change of basis: every rotation R becomes M R M^T, every vector v becomes M v
    local = geo.quat_mul(geo.quat_mul(mq, local), geo.quat_conj(mq))
    offsets = offsets @ m.T
    offsets[0] = 0.0
    fps = 1.0 / bvh.frame_time
    fps = float(round(fps)) if abs(fps - round(fps)) < 0.01 else fps  # '.0083333' means 120 Hz
    return SourceMotion(bvh.names, bvh.parents, offsets, local, root_pos, fps, source)


def preset_for(names: tuple[str, ...]) -> dict[str, str]:
    """Returns the CMU preset whose joint names the skeleton has, or raises DataError."""
    for preset in PRESETS.values():
        if set(preset.values()) <= set(names):
            return preset
    raise DataError(
        f"no joint-mapping preset fits this skeleton ({', '.join(names[:8])}, ...); pass --mapping"
    )


def import_bvh(
    path: str | Path,
    mapping: dict[str, str] | None = None,
    scale: float | str = "auto",
    up_axis: str = "y",
    drop_tpose: bool | str = "auto",
    name: str | None = None,
) -> MotionClip:
    """Returns our retargeted clip of the BVH file at `path` (mapping defaults to the matching CMU preset)."""
    bvh = parse_bvh(path)
    mapping = mapping or preset_for(bvh.names)
    for body, joint in mapping.items():
        if joint not in bvh.names:
            raise DataError(f"{path}: mapping names unknown joint '{joint}' (for our '{body}')")
    s = _guess_scale(bvh, mapping) if scale == "auto" else float(scale)
    drop = _is_tpose_frame(bvh) if drop_tpose == "auto" else bool(drop_tpose)
    src = to_source(bvh, str(path), s, up_axis, drop)
    return retarget(src, mapping, name or Path(path).stem)

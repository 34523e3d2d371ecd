"""BVH importer: parse the hierarchy and frames, convert to a z-up SourceMotion, retarget with a mapping.

Rotation channels compose in the order listed (`Zrotation Yrotation Xrotation` = Rz @ Ry @ Rx, degrees),
so every order works; channel names are read case-insensitively and headers may use tabs. Root position
channels are added to the root offset (non-zero offsets are kept). `up_axis='y'` (BVH default, CMU) maps
source (x, y, z) to our (y, z, x): up becomes z, the CMU left (+x) becomes our +y. `scale` converts file
units to metres ('auto' guesses m, cm, CMU units 0.056444, inches or mm from the leg length). cgspeed CMU
conversions start with a T-pose reference frame whose rotations are all integers; `drop_tpose='auto'`
removes it. The joint mapping comes from `bvh_mapping.choose_mapping` unless one is passed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.motion.clip import MotionClip
from physhsi.motion.importers.bvh_mapping import PRESETS, choose_mapping, describe
from physhsi.motion.importers.retarget import SourceMotion, leg_length, retarget

__all__ = ["PRESETS", "BvhData", "import_bvh", "parse_bvh", "to_source"]

CMU_SCALE = 0.056444  # CMU / cgspeed BVH units -> metres (poselib retarget_cmu_to_amp.json)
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


class _Hierarchy:
    """The joint tree of a BVH HIERARCHY section, built one tokenized line at a time."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.stack: list[int] = []
        self.in_end = 0  # depth counter inside "End Site" blocks, which carry no channels

    def feed(self, tok: list[str]) -> None:
        """Takes one non-empty line's tokens (ROOT/JOINT, End Site, OFFSET, CHANNELS, braces)."""
        if tok[0] in ("ROOT", "JOINT"):
            self.names.append(tok[1] if len(tok) > 1 else f"joint{len(self.names)}")
            self.parents.append(self.stack[-1] if self.stack else -1)
            self.offsets.append([0.0, 0.0, 0.0])
            self.channels.append(())
            self.stack.append(len(self.names) - 1)
        elif tok[0] == "End":
            self.in_end += 1
        elif tok[0] == "OFFSET" and not self.in_end:
            self.offsets[self.stack[-1]] = [float(v) for v in tok[1:4]]
        elif tok[0] == "CHANNELS" and not self.in_end:
            # Case differs between exporters (Xrotation, XROTATION): normalise to 'Xrotation'.
            self.channels[self.stack[-1]] = tuple(
                c[0].upper() + c[1:].lower() for c in tok[2 : 2 + int(tok[1])]
            )
        elif tok[0] == "}":
            if self.in_end:
                self.in_end -= 1
            else:
                self.stack.pop()


def parse_bvh(path: str | Path) -> BvhData:
    """Returns the parsed BVH file at `path`; DataError naming the file and line on malformed input."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read BVH ({exc})") from exc
    tree = _Hierarchy()
    i = 0
    try:
        while i < len(lines):
            tok = lines[i].split()
            i += 1
            if tok and tok[0] == "MOTION":
                break
            if tok and tok[0] != "HIERARCHY":
                tree.feed(tok)
        while i < len(lines) and not lines[i].strip():
            i += 1
        n_frames, frame_time, frames = _read_motion(lines, i)
    except (IndexError, ValueError) as exc:
        raise DataError(f"{path}: malformed BVH near line {i + 1} ({exc})") from exc
    n_chan = sum(len(c) for c in tree.channels)
    if not tree.names or frames.ndim != 2 or frames.shape != (n_frames, n_chan):
        raise DataError(
            f"{path}: field 'MOTION' has {frames.shape} values, expected {n_frames} x {n_chan} channels"
        )
    if not 0 < frame_time < np.inf:
        raise DataError(f"{path}: field 'Frame Time' must be a positive number of seconds, got {frame_time}")
    names, parents, channels = tuple(tree.names), tuple(tree.parents), tuple(tree.channels)
    return BvhData(names, parents, np.array(tree.offsets), channels, frames, frame_time)


def _read_motion(lines: list[str], i: int) -> tuple[int, float, np.ndarray]:
    """Returns (frame count, frame time s, channel values [T, C]) of the MOTION section whose 'Frames:'
    line is `lines[i]`; raises IndexError / ValueError on malformed text (the caller names the line)."""
    n_frames = int(lines[i].split(":")[1])
    frame_time = float(lines[i + 1].split(":")[1])
    rows = [ln.split() for ln in lines[i + 2 :] if ln.strip()][:n_frames]
    return n_frames, frame_time, np.array(rows, dtype=np.float64)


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


def _rest_positions(bvh: BvhData) -> np.ndarray:
    """Returns the rest-pose joint positions [J, 3] (file units and axes, root at its offset)."""
    from physhsi.motion.skeleton import chain_fk

    ident = geo.quat_identity((len(bvh.names),))
    return chain_fk(np.zeros(3), ident[0], ident, bvh.offsets, bvh.parents)[0]


def _scale(bvh: BvhData, mapping: dict[str, str], scale: float | str, where: str) -> float:
    """Returns file units -> metres: `scale` itself, or the guess from the leg length when 'auto'."""
    if scale == "auto":
        try:
            return _guess_scale(bvh, mapping)
        except DataError as exc:
            raise DataError(f"{where}: {exc}") from None
    try:
        value = float(scale)
    except (TypeError, ValueError):
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise DataError(
            f"--scale: expected 'auto' or a positive number of metres per file unit, got {scale!r}"
        )
    return value


def _guess_scale(bvh: BvhData, mapping: dict[str, str]) -> float:
    """Returns file units -> metres from the left leg length (about 0.85 m for an adult)."""
    rest = _rest_positions(bvh)
    idx = [
        bvh.names.index(mapping[b])
        for b in ("left_thigh", "left_shin", "left_foot")
        if mapping.get(b) in bvh.names
    ]
    if len(idx) != 3:
        return 1.0
    leg = leg_length(rest, *idx)
    for scale in (1.0, 0.01, CMU_SCALE, 0.0254, 0.001):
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


def import_bvh(
    path: str | Path,
    mapping: dict[str, str] | None = None,
    scale: float | str = "auto",
    up_axis: str = "y",
    drop_tpose: bool | str = "auto",
    name: str | None = None,
    report: Callable[[str], None] | None = None,
) -> MotionClip:
    """Returns our retargeted clip of the BVH file at `path`.

    `mapping` {our body: joint} overrides the automatic choice (a preset, else name + hierarchy matching,
    see `bvh_mapping`); `report` receives one line naming the mapping used.
    """
    bvh = parse_bvh(path)
    if mapping is None:
        rest = _rest_positions(bvh)
        how, mapping = choose_mapping(bvh.names, bvh.parents, rest, str(path))
    else:
        how = "from --mapping"
    for body, joint in mapping.items():
        if joint not in bvh.names:
            raise DataError(f"{path}: mapping names unknown joint '{joint}' (for our '{body}')")
    if report is not None:
        report(f"{path}: {describe(how, mapping)}")
    s = _scale(bvh, mapping, scale, str(path))
    drop = _is_tpose_frame(bvh) if drop_tpose == "auto" else bool(drop_tpose)
    src = to_source(bvh, str(path), s, up_axis, drop)
    return retarget(src, mapping, name or Path(path).stem)

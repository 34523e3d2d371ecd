"""MotionLibrary: the demo data behind reference-state init (RSI) and the discriminator.

A library is a weighted list of clips (a dataset YAML: a list of `{file, weight}`, or `{motions: [...]}`,
files relative to the YAML; a folder of `.npz` clips; or 'builtin', the synthesized default set). The index
(names, lengths, objects) is read first; arrays load on first sampling, are resampled to the control rate
and turned into per-frame arrays once: velocities by finite differences and key-body positions by our
forward kinematics, features by `physhsi.features.state_features` (the env's own feature function).
Sampling is then integer gathers: clip by weight x length, frame uniformly within the clip.
Clips without an object (locomotion) get a placeholder object per sample, 1-10 m away with a random yaw,
so the scene-conditioned discriminator always sees object features. With `locomotion_goal="ahead"` (the
default) a frame whose clip travels on (>= 0.5 m within the next 2 s) gets its object ahead, in the
direction it travels (+-20 degrees): demos then show walking *towards* the object, which is what the
tasks ask for. Uniformly random bearings (`"random"`, the previous behaviour) make a scene-conditioned
discriminator mark "walks at the object" as a non-demo feature.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from physhsi import features
from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants, kinematics
from physhsi.motion.clip import MotionClip, load_clip
from physhsi.motion.mirror import MIRROR_SUFFIX, mirror_clip

LOCOMOTION_GOALS = ("ahead", "random")
AHEAD_SECONDS = 2.0  # look-ahead window for a locomotion frame's travel direction
AHEAD_MIN_TRAVEL = 0.5  # m within that window; less counts as standing (random bearing)
AHEAD_SPREAD = np.deg2rad(20.0)  # +- bearing noise around the travel direction


@dataclass(frozen=True)
class ClipEntry:
    """One index row: clip file, name, frame count, fps, object category ('' = none) and dataset weight."""

    path: Path
    name: str
    frames: int
    fps: float
    category: str
    weight: float
    mirrored: bool = False  # the left/right reflection of the file's motion (physhsi/motion/mirror.py)

    @property
    def duration(self) -> float:
        """Returns the clip length in seconds."""
        return (self.frames - 1) / self.fps


@dataclass(frozen=True)
class CharacterState:
    """The humanoid's full kinematic state (world frame; m, rad, s), of one character (root_pos [3],
    root_quat [4] wxyz, root_linvel [3], root_angvel [3], dof_pos [28], dof_vel [28]) or of N ([N, 3] ...).
    The fields a reference start of the env (`physhsi.envs.core.ReferenceState`) and a batch of library
    samples (`ReferenceStates`) share."""

    root_pos: np.ndarray
    root_quat: np.ndarray
    root_linvel: np.ndarray
    root_angvel: np.ndarray
    dof_pos: np.ndarray
    dof_vel: np.ndarray


@dataclass(frozen=True)
class ReferenceStates(CharacterState):
    """Sampled full states (world frame; m, rad, s): root_pos [N,3], root_quat [N,4] wxyz, root_linvel
    [N,3], root_angvel [N,3], dof_pos [N,28], dof_vel [N,28], obj_pos [N,3], obj_quat [N,4],
    has_object [N] (False: random placeholder object), clip [N] index, time [N] (s) in the clip and frame
    [N], the global frame index into the library's per-frame arrays."""

    obj_pos: np.ndarray
    obj_quat: np.ndarray
    has_object: np.ndarray
    clip: np.ndarray
    time: np.ndarray
    frame: np.ndarray


def read_dataset(path: str | Path) -> list[tuple[Path, float]]:
    """Returns [(clip path, weight)] of a dataset YAML or a folder of `.npz` clips (weight 1 each)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.npz"))
        if not files:
            raise DataError(f"{path}: no .npz motion clips in this folder")
        return [(f, 1.0) for f in files]
    if path.suffix == ".npz":
        return [(path, 1.0)]
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise DataError(f"{path}: cannot read dataset YAML ({exc})") from exc
    items = data.get("motions") if isinstance(data, dict) else data
    if not isinstance(items, list) or not items:
        raise DataError(f"{path}: a dataset is a non-empty list of {{file, weight}} (or under 'motions')")
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict) or "file" not in item:
            raise DataError(f"{path}: motions[{i}] needs a 'file' field")
        weight = item.get("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, int | float) or weight < 0:
            raise DataError(f"{path}: motions[{i}].weight must be a number >= 0, got {weight!r}")
        f = (path.parent / str(item["file"])).resolve()
        if not f.exists():
            raise DataError(f"{path}: motions[{i}].file '{item['file']}' does not exist")
        out.append((f, float(weight)))
    return out


def _entry(path: Path, weight: float) -> ClipEntry:
    """Returns the index row of a clip file, reading only its small members."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            frames = int(npz["root_pos"].shape[0])
            fps = float(npz["fps"])
            name = str(npz["name"]) if "name" in npz.files else path.stem
            cat = str(npz["object_category"]) if "object_category" in npz.files else ""
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(f"{path}: not a readable motion clip ({exc})") from exc
    return ClipEntry(path, name, frames, fps, cat, weight)


def resample(clip: MotionClip, hz: float) -> dict[str, np.ndarray]:
    """Returns root_pos, root_quat, dof_pos (and obj_pos, obj_quat) resampled to `hz` frames per second
    (linear / slerp interpolation); arrays [T', ...] with T' = floor(duration * hz) + 1."""
    n = int(np.floor(clip.duration * hz + 1e-9)) + 1
    x = np.minimum(np.arange(n) / hz * clip.fps, clip.num_frames - 1)
    i0 = np.minimum(np.floor(x).astype(int), clip.num_frames - 2)
    a = (x - i0)[:, None]

    def lerp(v: np.ndarray) -> np.ndarray:
        return v[i0] * (1 - a) + v[i0 + 1] * a

    out = {"root_pos": lerp(clip.root_pos), "dof_pos": lerp(clip.dof_pos)}
    out["root_quat"] = geo.slerp(clip.root_quat[i0], clip.root_quat[i0 + 1], a[:, 0])
    if clip.obj is not None:
        out["obj_pos"] = lerp(clip.obj.pos)
        out["obj_quat"] = geo.slerp(clip.obj.quat[i0], clip.obj.quat[i0 + 1], a[:, 0])
    return out


class MotionLibrary:
    """Weighted clips with precomputed per-frame states and features for fast batched sampling."""

    def __init__(self, clips: list[tuple[Path, float]], control_hz: float = 30.0, history: int = 2,
                 object_distance: tuple[float, float] = (1.0, 10.0),
                 locomotion_goal: str = "ahead", mirror: bool = False) -> None:  # fmt: skip
        if history < 1:
            raise DataError(f"amp history must be >= 1, got {history}")
        if locomotion_goal not in LOCOMOTION_GOALS:
            raise DataError(f"motion.locomotion_goal: {locomotion_goal!r} is not one of {LOCOMOTION_GOALS}")
        self.locomotion_goal = locomotion_goal
        self.entries = [_entry(Path(p), w) for p, w in clips]
        if mirror:  # every clip also reflected left/right, with the same weight
            self.entries += [replace(e, name=e.name + MIRROR_SUFFIX, mirrored=True) for e in self.entries]
        if sum(e.weight for e in self.entries) <= 0:
            raise DataError("motion dataset: every clip has weight 0")
        self.control_hz = float(control_hz)
        self.history = int(history)
        self.object_distance = object_distance
        self._frames: dict[str, np.ndarray] | None = None

    @classmethod
    def from_config(cls, cfg: Any) -> MotionLibrary:
        """Returns the library named by cfg.motion.dataset ('builtin', a dataset YAML or a clip folder)."""
        dataset = cfg.motion.dataset
        if dataset == "builtin":
            from physhsi.motion.synth import ensure_builtin

            dataset = ensure_builtin(cfg.motion.cache_dir)
        return cls(read_dataset(dataset), cfg.env.control_hz, cfg.env.amp_history,
                   (cfg.env.min_object_distance, cfg.env.max_object_distance),
                   cfg.motion.locomotion_goal, cfg.motion.mirror)  # fmt: skip

    def __len__(self) -> int:
        return len(self.entries)

    def clip(self, i: int) -> MotionClip:
        """Returns clip `i` (loaded on first use, then cached)."""
        entry = self.entries[i]
        return _cached_mirror(entry.path) if entry.mirrored else _cached_clip(entry.path)

    def frames(self) -> dict[str, np.ndarray]:
        """Returns the per-frame arrays of every clip at the control rate (read-only by convention):
        per frame `features` [G, 114], `clip` [G], root and DoF states, ...; per clip `start`, `length`; per frame `last`, the global index of its clip's last frame."""
        return self._build()

    def _build(self) -> dict[str, np.ndarray]:
        """Returns (and caches) the concatenated per-frame arrays of every clip at the control rate."""
        if self._frames is not None:
            return self._frames
        parts: dict[str, list[np.ndarray]] = {}
        for i in range(len(self.entries)):
            for k, v in _clip_frames(self.clip(i), self.control_hz, i).items():
                parts.setdefault(k, []).append(v)
        frames = {k: np.concatenate(v) for k, v in parts.items()}
        lengths = np.array([len(v) for v in parts["clip"]])
        frames["start"] = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        frames["length"] = lengths
        frames["last"] = (frames["start"] + lengths - 1)[frames["clip"]]  # per frame: its clip's last frame
        weights = (
            np.array([e.weight for e in self.entries])
            * np.maximum(lengths - self.history, 1)
            / self.control_hz
        )
        frames["cdf"] = np.cumsum(weights) / weights.sum()
        frames["travel"] = _travel_directions(frames["root_pos"], frames["start"], lengths, self.control_hz)
        self._frames = frames
        return frames

    def _sample_frames(self, n: int, rng: np.random.Generator, min_offset: int) -> np.ndarray:
        """Returns global frame indices [n]: clips by weight x length, frames uniform in [min_offset, T)."""
        fr = self._build()
        c = np.minimum(np.searchsorted(fr["cdf"], rng.random(n), side="right"), len(self.entries) - 1)
        length = fr["length"][c]
        lo = np.minimum(min_offset, length - 1)
        return fr["start"][c] + lo + (rng.random(n) * (length - lo)).astype(np.int64)

    def _random_objects(self, frames: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Returns placeholder object positions [N, 3] (on the floor, 1-10 m from the roots of global
        `frames` [N]; ahead of a travelling clip, see the module docstring) and yaw quats [N, 4]."""
        fr = self._build()
        root_pos = fr["root_pos"][frames]
        n = root_pos.shape[0]
        d = rng.uniform(*self.object_distance, n)
        bearing = rng.uniform(-np.pi, np.pi, n)
        if self.locomotion_goal == "ahead":
            travel = fr["travel"][frames]
            moving = np.any(travel != 0.0, axis=1)
            ahead = np.arctan2(travel[:, 1], travel[:, 0]) + rng.uniform(-AHEAD_SPREAD, AHEAD_SPREAD, n)
            bearing = np.where(moving, ahead, bearing)
        pos = np.stack(
            [root_pos[:, 0] + d * np.cos(bearing), root_pos[:, 1] + d * np.sin(bearing), np.zeros(n)], 1
        )
        return pos, geo.yaw_quat(np.asarray(rng.uniform(-np.pi, np.pi, n)))

    def sample_reference_states(self, n: int, rng: np.random.Generator) -> ReferenceStates:
        """Returns `n` reference states for RSI at random times (clip and frame chosen as for demos)."""
        fr = self._build()
        g = self._sample_frames(n, rng, 0)
        has = fr["has_object"][g]
        obj_pos, obj_quat = fr["obj_pos"][g].copy(), fr["obj_quat"][g].copy()
        rp, rq = self._random_objects(g, rng)
        obj_pos[~has], obj_quat[~has] = rp[~has], rq[~has]
        clip = fr["clip"][g]
        return ReferenceStates(
            fr["root_pos"][g], fr["root_quat"][g], fr["root_linvel"][g], fr["root_angvel"][g],
            fr["dof_pos"][g], fr["dof_vel"][g], obj_pos, obj_quat, has, clip,
            (g - fr["start"][clip]) / self.control_hz, g,
        )  # fmt: skip

    def sample_demo_observations(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Returns `n` discriminator demo inputs float32 [n, H*114]: H consecutive states (oldest first)
        through `features.amp_observation`, with object features (random objects for object-less clips)."""
        fr = self._build()
        h = self.history
        last = self._sample_frames(n, rng, h - 1)
        idx = last[:, None] - np.arange(h - 1, -1, -1)[None, :]  # [n, H], oldest first
        states = np.take(fr["features"], idx.reshape(-1), axis=0).reshape(
            n, h, features.STATE_DIM
        )  # [n, H, 114]
        free = np.flatnonzero(~fr["has_object"][last])
        if free.size:
            obj_pos, obj_quat = self._random_objects(last[free], rng)
            rows = idx[free]
            states[free, :, features.OBJ_POS.start : features.OBJ_ROT.stop] = _object_features(
                fr["root_pos"][rows], fr["heading"][rows], obj_pos, geo.heading_angle(obj_quat)
            )
        return features.amp_observation(np.swapaxes(states, 0, 1))


def _travel_directions(root_pos: np.ndarray, start: np.ndarray, length: np.ndarray, hz: float) -> np.ndarray:
    """Returns per-frame unit travel directions [N, 2] (xy, world): the root displacement over the next
    `AHEAD_SECONDS` within the clip (the last such window near the clip's end), zero where it is shorter
    than `AHEAD_MIN_TRAVEL` m (standing, sitting)."""
    out = np.zeros((len(root_pos), 2))
    window = round(AHEAD_SECONDS * hz)
    for s, n in zip(start.tolist(), length.tolist(), strict=True):
        k = np.arange(n)
        a = np.maximum(np.minimum(k, n - 1 - window), 0)  # near the end: the clip's last window
        b = np.minimum(a + window, n - 1)
        disp = root_pos[s + b, :2] - root_pos[s + a, :2]
        norm = np.linalg.norm(disp, axis=1)
        out[s : s + n] = np.where(
            (norm >= AHEAD_MIN_TRAVEL)[:, None], disp / np.maximum(norm, 1e-9)[:, None], 0.0
        )
    return out


def _object_features(
    root_pos: np.ndarray, heading: np.ndarray, obj_pos: np.ndarray, obj_yaw: np.ndarray
) -> np.ndarray:
    """Returns the OBJ_POS ++ OBJ_ROT features [M, H, 9] of a static yaw-only object at obj_pos [M, 3] /
    obj_yaw [M] seen from roots at root_pos [M, H, 3] with headings [M, H] (the same maths as
    `features.state_features` for a yaw-only object quaternion)."""
    c, s = np.cos(heading), np.sin(heading)
    d = obj_pos[:, None, :] - root_pos
    rel = obj_yaw[:, None] - heading
    zeros = np.zeros_like(rel)
    return np.stack(
        [c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2],
         np.cos(rel), np.sin(rel), zeros, zeros, zeros, zeros + 1.0],
        axis=-1,
    )  # fmt: skip


@lru_cache(maxsize=512)
def _cached_clip(path: Path) -> MotionClip:
    return load_clip(path)


@lru_cache(maxsize=64)
def _cached_mirror(path: Path) -> MotionClip:
    return mirror_clip(_cached_clip(path))


def _clip_frames(clip: MotionClip, hz: float, index: int) -> dict[str, np.ndarray]:
    """Returns the per-frame arrays of one clip at `hz`: states, key bodies, features [T, 114] etc."""
    r = resample(clip, hz)
    t = r["root_pos"].shape[0]
    if t < 2:
        raise DataError(f"{clip.source or clip.name}: clip shorter than two control steps at {hz} Hz")
    lin = kinematics.root_linear_velocity(r["root_pos"], hz)
    ang = kinematics.root_angular_velocity(r["root_quat"], hz)
    dof_vel = kinematics.dof_velocities(r["dof_pos"], hz)
    body_pos, _ = kinematics.forward_kinematics(r["root_pos"], r["root_quat"], r["dof_pos"])
    has = "obj_pos" in r
    obj_pos = r["obj_pos"] if has else np.zeros((t, 3))
    obj_quat = r["obj_quat"] if has else geo.quat_identity((t,))
    key = body_pos[:, list(constants.KEY_BODY_IDS)]
    feats = features.state_features(
        r["root_pos"], r["root_quat"], lin, ang, r["dof_pos"], dof_vel, key, obj_pos, obj_quat
    )
    return {
        "root_pos": r["root_pos"], "root_quat": r["root_quat"], "root_linvel": lin, "root_angvel": ang,
        "dof_pos": r["dof_pos"], "dof_vel": dof_vel, "obj_pos": obj_pos, "obj_quat": obj_quat,
        "has_object": np.full(t, has), "clip": np.full(t, index), "features": feats,
        "heading": geo.heading_angle(r["root_quat"]),
    }  # fmt: skip

"""Deterministic procedural clips; the built-in dataset is now real mocap (`physhsi.motion.builtin_real`)
and keeps only the synthesized clips of skills no real clip covers (see docs/motion-format.md).

We cannot ship SAMP or AMASS, so `physhsi motions synth --out DIR` (or the first use of the 'builtin'
dataset, into `cfg.motion.cache_dir` or ~/.cache/physhsi/motions) generates, at 30 fps:
idle; walks at 0.6-1.4 m/s with turns (start and stop included); walk to a seat, turn, sit down, stand up
for seats of several heights; sit on the edge of a bed or sofa, lie down on the back, get up; walk to a
box, pick it up with both hands, carry it along a curve and put it down (box trajectory included).
Kinematic synthesis only: gait generator with planted feet (`gait`), keyframed poses with leg / arm IK
(`interact`), smooth blends. Each generator also returns measurement masks (planted feet, seated, lying,
box held) that the tests use to check the physical plausibility of every clip.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from physhsi import geometry as geo
from physhsi.motion import gait, interact
from physhsi.motion.clip import MotionClip, ObjectTrack, save_clip
from physhsi.motion.gait import Track

FPS = 30.0
SYNTH_VERSION = 1  # bump when the generators change: cached datasets are regenerated
Info = dict[str, Any]


def _clip(name: str, track: Track, obj: ObjectTrack | None, generator: str) -> MotionClip:
    return MotionClip(
        name, FPS, track.root_pos, geo.quat_normalize(track.root_quat), track.dof, f"synth:{generator}", obj
    )


def _static(
    category: str, dims: tuple[float, ...], frames: int, targets: Mapping[str, tuple[float, ...]]
) -> ObjectTrack:
    """Returns a still object at the world origin (yaw 0) for `frames` frames."""
    return ObjectTrack(
        category=category,
        dims=np.array(dims, dtype=float),
        pos=np.zeros((frames, 3)),
        quat=geo.quat_identity((frames,)),
        targets=np.array(list(targets.values()), dtype=float).reshape(-1, 3),
        target_names=tuple(targets),
    )


def _mask(parts: list[Track], flags: list[bool]) -> np.ndarray:
    return np.concatenate([np.full(p.frames, f) for p, f in zip(parts, flags, strict=True)])


def idle(seconds: float = 8.0) -> tuple[MotionClip, Info]:
    """Returns a standing idle clip: feet planted, gentle pelvis sway, arms and head moving a little."""
    t = np.arange(int(seconds * FPS) + 1) / FPS
    feet, fyaw = gait.stance_feet(np.zeros(2), 0.0)
    root = np.stack([0.015 * np.sin(0.9 * t), 0.02 * np.sin(0.6 * t), 0.87 + 0.006 * np.sin(1.3 * t)], axis=1)
    quat = geo.yaw_quat(0.06 * np.sin(0.4 * t))
    track = Track(root, quat, np.zeros((t.size, 28)), np.repeat(feet[None], t.size, 0),
                  np.repeat(fyaw[None], t.size, 0), np.ones((t.size, 2), dtype=bool))  # fmt: skip
    gait.legs_to(track)
    gait.rest_arms(track.dof)
    track.dof[:, 3 + 2] = 0.3 * np.sin(0.5 * t)  # neck_z: looking around
    track.dof[:, 6 + 1] += 0.1 * np.sin(0.7 * t)
    track.dof[:, 10 + 1] += 0.1 * np.sin(0.7 * t + 1.0)
    return _clip("idle", track, None, "idle"), {"planted": track.planted}


def walk(speed: float, turn_rate: float, seconds: float = 7.0) -> tuple[MotionClip, Info]:
    """Returns a walk that starts and ends standing, at `speed` m/s turning at `turn_rate` rad/s."""
    xy, yaw = gait.path(FPS, seconds, speed, turn_rate)
    track = gait.walk(FPS, xy, yaw, 0.87, (0.0, seconds), step_time=0.56 - 0.1 * speed)
    name = f"walk_{speed:.1f}_{'left' if turn_rate > 0 else 'right' if turn_rate < 0 else 'straight'}"
    return _clip(name, track, None, "walk"), {"planted": track.planted}


def _approach(
    start: np.ndarray, stand: np.ndarray, final_yaw: float, walk_s: float = 3.5, turn_s: float = 1.4
) -> Track:
    """Returns a walk from `start` [2] to `stand` [2] followed by a turn on the spot to `final_yaw`."""
    n1, n2 = int(walk_s * FPS), int(turn_s * FPS)
    u = gait.smoothstep(np.arange(n1 + n2 + 1) / n1)
    xy = start + u[:, None] * (stand - start)
    travel = float(np.arctan2(*(stand - start)[::-1]))
    turn = travel + np.angle(np.exp(1j * (final_yaw - travel)))
    yaw = travel + gait.smoothstep((np.arange(n1 + n2 + 1) - n1 + 8) / n2) * (turn - travel)
    return gait.walk(FPS, xy, yaw, 0.87, (0.0, (n1 + n2) / FPS), step_time=0.5)


def sit(seat_h: float, category: str = "chair") -> tuple[MotionClip, Info]:
    """Returns: walk to a seat of height `seat_h` (m) at the origin (front +x), turn, sit, stand up."""
    seated_xy = np.array([-0.05, 0.0])
    stand_xy = seated_xy + np.array([0.42, 0.0])  # feet under the knees once seated
    approach = _approach(np.array([3.2, 0.8]), stand_xy, 0.0)
    down = interact.sit_down(FPS, approach, seated_xy, seat_h)
    rest = interact.hold(down, 2.5, FPS)
    up = interact.reverse(down)
    end = interact.hold(up, 1.0, FPS)
    parts = [approach, down, rest, up, end]
    track = Track.concat(parts)
    dims = (0.5, 0.5, 0.85) if category == "chair" else (0.9, 1.8, 0.8)
    obj = _static(category, dims, track.frames, {"seat": (seated_xy[0], 0.0, seat_h)})
    info = {
        "planted": track.planted,
        "seated": _mask(parts, [False, False, True, False, False]),
        "seat_h": seat_h,
    }
    return _clip(f"sit_{category}_{seat_h:.2f}", track, obj, "sit"), info


def lie(bed_h: float, category: str = "bed") -> tuple[MotionClip, Info]:
    """Returns: sit on the long side of a bed / sofa (top at `bed_h` m), lie down on the back with the head
    towards +y, stay, get up and stand."""
    width = 1.4 if category == "bed" else 0.8
    seated_xy = np.array([width / 2 - 0.25, 0.0])
    stand_xy = seated_xy + np.array([0.42, 0.0])
    feet, fyaw = gait.stance_feet(stand_xy, 0.0)
    start = Track(np.array([[*stand_xy, interact.STAND_Z]]), geo.quat_identity((1,)), np.zeros((1, 28)),
                  feet[None], fyaw[None], np.ones((1, 2), dtype=bool))  # fmt: skip
    gait.legs_to(start)
    gait.rest_arms(start.dof)
    stand = interact.hold(start, 0.5, FPS)
    down = interact.sit_down(FPS, stand, seated_xy, bed_h)
    edge = interact.hold(down, 0.5, FPS)
    lay = interact.lie_down(FPS, down, bed_h, np.array([-seated_xy[0], 0.0]))
    rest = interact.hold(lay, 3.0, FPS)
    parts = [stand, down, edge, lay, rest, interact.reverse(lay), edge, interact.reverse(down), stand]
    track = Track.concat(parts)
    targets = {
        "lie_hip": (0.0, 0.0, bed_h),
        "lie_head": (0.0, 0.75, bed_h),
        "seat": (seated_xy[0], 0.0, bed_h),
    }
    obj = _static(category, (width, 2.0, bed_h), track.frames, targets)
    flags = [False, False, False, False, True, False, False, False, False]
    info = {"planted": track.planted, "lying": _mask(parts, flags), "bed_h": bed_h}
    return _clip(f"lie_{category}_{bed_h:.2f}", track, obj, "lie"), info


def carry(dims: tuple[float, float, float]) -> tuple[MotionClip, Info]:
    """Returns: walk to a box (extents `dims` m) on the floor, pick it up by its sides, carry it along a
    curve, put it down, stand."""
    d = np.array(dims, dtype=float)
    xy, yaw = gait.path(FPS, 3.5, 1.0, 0.0)
    approach = gait.walk(FPS, xy - xy[-1] - [0.0, 0.0], yaw, 0.87, (0.0, 3.5))
    pick, box_p1, box_q1, held1 = interact.pick_up(FPS, approach, d)
    xy2, yaw2 = gait.path(FPS, 5.0, 0.8, 0.5)
    carry_walk = gait.walk(FPS, xy2 + pick.root_pos[-1, :2], yaw2, 0.87, (0.0, 5.0))
    box_p2, box_q2 = interact.carry_pose(carry_walk.root_pos, yaw2, d)
    interact.hands_on_box(carry_walk, box_p2, box_q2, d)
    free = interact.hold(carry_walk, 1.0 / FPS, FPS)
    gait.rest_arms(free.dof)
    free.dof[:, 6 + 1] = free.dof[:, 10 + 1] = 0.0
    put, box_p3, box_q3, held3 = interact.pick_up(FPS, free, d)
    put, box_p3, box_q3, held3 = interact.reverse(put), box_p3[::-1], box_q3[::-1], held3[::-1]
    end = interact.hold(put, 1.0, FPS)
    box_end = (np.repeat(box_p3[-1:], end.frames, 0), np.repeat(box_q3[-1:], end.frames, 0))
    parts = [approach, pick, carry_walk, put, end]
    track = Track.concat(parts)
    pos = np.concatenate([np.repeat(box_p1[:1], approach.frames, 0), box_p1, box_p2, box_p3, box_end[0]])
    quat = np.concatenate([np.repeat(box_q1[:1], approach.frames, 0), box_q1, box_q2, box_q3, box_end[1]])
    grasp = interact.box_grasp_points(d)
    obj = ObjectTrack("box", d, pos, geo.quat_normalize(quat), grasp, ("grasp_right", "grasp_left"))
    held = np.concatenate([np.zeros(approach.frames, bool), held1, np.ones(carry_walk.frames, bool), held3,
                           np.zeros(end.frames, bool)])  # fmt: skip
    name = "carry_box_" + "x".join(f"{v:.2f}" for v in dims)
    return _clip(name, track, obj, "carry"), {"planted": track.planted, "held": held, "dims": d}


GENERATORS: tuple[tuple[Callable[..., tuple[MotionClip, Info]], tuple[Any, ...], float], ...] = (
    (idle, (), 1.0),
    (walk, (0.6, 0.0), 1.0),
    (walk, (1.0, 0.5), 1.0),
    (walk, (1.0, -0.5), 1.0),
    (walk, (1.4, 0.0), 1.0),
    (walk, (1.4, 0.3), 1.0),
    (sit, (0.36, "chair"), 1.0),
    (sit, (0.42, "chair"), 1.0),
    (sit, (0.48, "chair"), 1.0),
    (sit, (0.43, "sofa"), 1.0),
    (lie, (0.50, "bed"), 1.0),
    (lie, (0.43, "sofa"), 1.0),
    (carry, ((0.40, 0.30, 0.25),), 1.5),
    (carry, ((0.50, 0.35, 0.30),), 1.5),
    (carry, ((0.40, 0.45, 0.40),), 1.5),
)  # (generator, args, dataset weight)


def synthesize_all() -> list[tuple[MotionClip, Info, float]]:
    """Returns every built-in clip with its measurement info and dataset weight (deterministic)."""
    return [(*fn(*args), weight) for fn, args, weight in GENERATORS]


def write_builtin(out_dir: str | Path) -> Path:
    """Writes the built-in clips and `dataset.yaml` ({file, weight} list) into `out_dir`; returns the
    dataset YAML path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for clip, _, weight in synthesize_all():
        save_clip(clip, out / f"{clip.name}.npz")
        entries.append({"file": f"{clip.name}.npz", "weight": weight})
    dataset = out / "dataset.yaml"
    dataset.write_text(yaml.safe_dump({"synth_version": SYNTH_VERSION, "motions": entries}, sort_keys=False))
    return dataset


def ensure_builtin(cache_dir: str | Path = "") -> Path:
    """Returns the dataset YAML of the built-in clips: the packaged real-mocap dataset
    (`physhsi/data/motions/dataset.yaml`, built by `physhsi.motion.builtin_real`, which includes the kept
    synthesized clips) when present; otherwise the fully synthesized set, generated on first use into
    `cache_dir` ('' = ~/.cache/physhsi/motions) and regenerated when made by another SYNTH_VERSION."""
    packaged = Path(__file__).resolve().parents[1] / "data" / "motions" / "dataset.yaml"
    if packaged.exists():
        return packaged
    base = Path(cache_dir).expanduser() if cache_dir else Path.home() / ".cache" / "physhsi" / "motions"
    out = base / f"builtin-v{SYNTH_VERSION}"
    dataset = out / "dataset.yaml"
    if not dataset.exists():
        write_builtin(out)
    return dataset

"""Placing an imported clip on the floor and its object from the clip's contacts (used by `builtin_real`).

All clips here are [T] frames of our humanoid (world z up, m, rad). Objects follow the conventions of
`physhsi.motion.synth`: furniture origin on the floor under its footprint, +x its front (a chair's open
side: the seated character faces +x), chair target `seat`; bed targets `lie_hip`, `lie_head` (head towards
+y), `seat`; boxes are centred on their own centre with targets `grasp_right`, `grasp_left`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import skeleton
from physhsi.motion.clip import MotionClip, ObjectTrack

SEAT_X = -0.05  # m, the seat target's x in the chair frame (synth's convention)
CHAIR_DIMS = (0.5, 0.5, 0.85)  # m; z grows with the seat height (backrest 0.4 m above the seat)
BED_SIZE = (1.4, 2.0)  # m, bed footprint (x across, y along the body)
BOX_DIMS = (0.3, 0.35, 0.3)  # m, a carried box (x depth towards the character, y width, z height)
HAND_R = 0.04  # m, the hand sphere radius
_HANDS = (5, 8)  # right_hand, left_hand body indices
_SEAT_GEOMS = tuple(
    i for i, n in enumerate(skeleton.GEOM_NAMES) if n in ("pelvis", "right_thigh", "left_thigh")
)
_BACK_GEOMS = tuple(i for i, n in enumerate(skeleton.GEOM_NAMES) if n in ("pelvis", "upper_waist", "torso"))


def standing_mask(clip: MotionClip, frac: float = 0.9) -> np.ndarray:
    """Returns a [T] bool mask of standing frames: pelvis height >= `frac` x its 95th percentile."""
    z = clip.root_pos[:, 2]
    return z >= frac * float(np.quantile(z, 0.95))


FLAT_TILT_MIN = np.deg2rad(3.0)  # rad: planted-foot tilt below this is left alone
PLANTED_SPEED = 0.15  # m/s: a foot slower than this, within PLANTED_HEIGHT of its lowest, is planted
PLANTED_HEIGHT = 0.03  # m


def flatten_feet(clip: MotionClip) -> tuple[MotionClip, dict[str, float]]:
    """Returns `clip` with a constant ankle correction per foot that makes the sole flat, on average, over
    the frames where that foot is planted, and the tilts removed (deg) per foot.

    Retargeting maps the source's foot bone onto our foot box, and mocap foot bones point down towards the
    toes: CMU standing frames came out with soles tilted 10-23 degrees, a pose our PD humanoid cannot hold
    (it falls in ~1 s). A bone-offset error is constant in the foot's frame, so the correction D (the
    inverse of the mean planted tilt) right-multiplies the ankle's local rotation in every frame.
    """
    pos, quat = skeleton.fk(clip.root_pos, clip.root_quat, clip.dof_pos)
    local = skeleton.dofs_to_local_quats(clip.dof_pos)
    dof = clip.dof_pos.copy()
    info: dict[str, float] = {}
    for foot, ankle in (("right_foot", "right_ankle"), ("left_foot", "left_ankle")):
        b = constants.BODY_INDEX[foot]
        z = pos[:, b, 2]
        speed = np.r_[0.0, np.linalg.norm(np.diff(pos[:, b, :2], axis=0), axis=1) * clip.fps]
        planted = (z < z.min() + PLANTED_HEIGHT) & (speed < PLANTED_SPEED)
        if planted.sum() < 3:
            continue
        tilt = geo.quat_mul(geo.heading_quat_inv(quat[planted, b]), quat[planted, b])  # [P, 4] yaw removed
        tilt = tilt * np.sign(tilt[:, :1] + 1e-12)
        mean = geo.quat_normalize(tilt.mean(axis=0))
        angle = 2.0 * float(np.arccos(np.clip(abs(mean[0]), 0.0, 1.0)))
        info[f"{foot}_tilt_deg"] = float(np.degrees(angle))
        if angle < FLAT_TILT_MIN:
            continue
        joint = next(j for j in constants.JOINTS if j.name == ankle)
        fixed = geo.quat_mul(local[:, b], geo.quat_conj(mean)[None])
        euler = np.unwrap(geo.quat_to_euler_xyz(fixed), axis=0)
        dof[:, joint.dofs] = np.clip(euler, constants.DOF_LOWER[joint.dofs], constants.DOF_UPPER[joint.dofs])
    return replace(clip, dof_pos=dof), info


def floor_on_standing(clip: MotionClip) -> MotionClip:
    """Returns `clip` shifted vertically so the lowest foot point over standing frames is at z = 0 (the
    2nd percentile of the per-frame lowest foot-box corner, robust to single glitches)."""
    pos, quat = skeleton.fk(clip.root_pos, clip.root_quat, clip.dof_pos)
    low = skeleton.foot_sole_z(pos, quat).min(axis=-1)[standing_mask(clip)]
    root = clip.root_pos.copy()
    root[:, 2] -= float(np.quantile(low, 0.02))
    return replace(clip, root_pos=root)


def _static(clip: MotionClip, category: str, dims: tuple[float, ...], xy: np.ndarray, yaw: float,
            targets: dict[str, tuple[float, float, float]]) -> MotionClip:  # fmt: skip
    """Returns `clip` with a still object of `category` at floor point `xy` [2] with heading `yaw` (rad)."""
    t = clip.num_frames
    obj = ObjectTrack(
        category=category,
        dims=np.array(dims, dtype=float),
        pos=np.repeat(np.array([[xy[0], xy[1], 0.0]]), t, 0),
        quat=np.repeat(geo.yaw_quat(np.array([yaw])), t, 0),
        targets=np.array(list(targets.values()), dtype=float).reshape(-1, 3),
        target_names=tuple(targets),
    )
    return replace(clip, obj=obj)


def _circular_mean(a: np.ndarray) -> float:
    return float(np.angle(np.mean(np.exp(1j * a))))


def _low_mask(clip: MotionClip, margin: float) -> np.ndarray:
    """Returns [T] bool: pelvis within `margin` m of its lowest height (seated / lying frames)."""
    z = clip.root_pos[:, 2]
    return z <= float(z.min()) + margin


def place_chair(clip: MotionClip) -> tuple[MotionClip, dict[str, float]]:
    """Returns the clip with a chair under the seated pelvis, and measurements (seat height, m; spread of
    the seated pelvis xy, m). Seat height = the lowest pelvis / thigh geom point while seated; the chair
    faces the seated character's heading; the seat target is the seated pelvis xy at the seat height."""
    seated = _low_mask(clip, 0.04)
    pos, quat = skeleton.fk(clip.root_pos[seated], clip.root_quat[seated], clip.dof_pos[seated])
    seat_h = float(np.median(skeleton.geom_lowest_z(pos, quat)[:, list(_SEAT_GEOMS)].min(axis=-1)))
    yaw = _circular_mean(geo.heading_angle(clip.root_quat[seated]))
    pelvis = np.median(clip.root_pos[seated, :2], axis=0)
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    origin = pelvis - SEAT_X * fwd
    dims = (CHAIR_DIMS[0], CHAIR_DIMS[1], max(CHAIR_DIMS[2], seat_h + 0.4))
    spread = float(np.linalg.norm(clip.root_pos[seated, :2] - pelvis, axis=1).max())
    placed = _static(clip, "chair", dims, origin, yaw, {"seat": (SEAT_X, 0.0, seat_h)})
    return placed, {"seat_h": seat_h, "seated_spread": spread, "seated_frames": float(seated.sum())}


def place_bed(clip: MotionClip) -> tuple[MotionClip, dict[str, float]]:
    """Returns the clip with a bed under the lying body (top = lowest pelvis / torso point while lying,
    at least 2 cm), origin under the lying pelvis, +y towards the head, and measurements."""
    lying = _low_mask(clip, 0.06)
    pos, quat = skeleton.fk(clip.root_pos[lying], clip.root_quat[lying], clip.dof_pos[lying])
    top = float(np.median(skeleton.geom_lowest_z(pos, quat)[:, list(_BACK_GEOMS)].min(axis=-1)))
    bed_h = max(top, 0.02)
    pelvis = np.median(pos[:, 0, :2], axis=0)
    head = np.median(pos[:, 2, :2], axis=0) - pelvis
    yaw = float(np.arctan2(head[1], head[0])) - np.pi / 2  # bed +y along pelvis -> head
    length = float(np.linalg.norm(head))
    targets = {
        "lie_hip": (0.0, 0.0, bed_h),
        "lie_head": (0.0, length, bed_h),
        "seat": (BED_SIZE[0] / 2 - 0.25, 0.0, bed_h),
    }
    placed = _static(clip, "bed", (BED_SIZE[0], BED_SIZE[1], bed_h), pelvis, yaw, targets)
    return placed, {"bed_h": bed_h, "lying_top": top, "lying_frames": float(lying.sum())}


def _lowest_in(z: np.ndarray, window: tuple[float, float] | None, fps: float) -> int:
    """Returns the frame of the lowest `z` [T] inside `window` (s) ([0, T) when None)."""
    if window is None:
        return -1
    a, b = int(window[0] * fps), min(int(window[1] * fps), z.size)
    return a + int(np.argmin(z[a:b]))


def place_box(clip: MotionClip, pick: tuple[float, float] | None, put: tuple[float, float] | None,
              blend_s: float = 0.3) -> tuple[MotionClip, dict[str, float]]:  # fmt: skip
    """Returns the clip with a box held between the hands: centred on the hand midpoint, below the hands
    by half its height, facing the character (+x towards it); on the floor before the pick-up (the
    lowest hand frame within `pick` s; None = held from the start) and after the put-down (`put`).
    The box blends over `blend_s` s between its floor and hand poses."""
    pos, _ = skeleton.fk(clip.root_pos, clip.root_quat, clip.dof_pos)
    mid = 0.5 * (pos[:, _HANDS[0]] + pos[:, _HANDS[1]])
    yaw = np.unwrap(geo.heading_angle(clip.root_quat))
    d = np.array(BOX_DIMS)
    held_pos = mid - np.array([0.0, 0.0, d[2] / 2 - HAND_R])
    t = clip.num_frames
    i_pick = _lowest_in(mid[:, 2], pick, clip.fps)
    i_put = _lowest_in(mid[:, 2], put, clip.fps)
    i_put = t if i_put < 0 else i_put
    box_pos, box_yaw = held_pos.copy(), yaw + np.pi
    w = np.ones(t)  # 1 = in the hands, 0 = on the floor
    n = max(1, int(blend_s * clip.fps))
    ramp = np.clip(np.arange(t, dtype=float), 0, None)
    if i_pick >= 0:
        w = np.minimum(w, np.clip((ramp - i_pick) / n, 0, 1))
        box_pos[: i_pick + 1] = [held_pos[i_pick, 0], held_pos[i_pick, 1], d[2] / 2]
        box_yaw[: i_pick + 1] = yaw[i_pick] + np.pi
    if i_put < t:
        w = np.minimum(w, np.clip((i_put - ramp) / n, 0, 1))
        box_pos[i_put:] = [held_pos[i_put, 0], held_pos[i_put, 1], d[2] / 2]
        box_yaw[i_put:] = yaw[i_put] + np.pi
    box_pos = w[:, None] * held_pos + (1 - w[:, None]) * box_pos
    box_pos[:, 2] = np.maximum(box_pos[:, 2], d[2] / 2)
    grasp = np.array(
        [[0.0, d[1] / 2 + HAND_R, d[2] / 2 - HAND_R], [0.0, -d[1] / 2 - HAND_R, d[2] / 2 - HAND_R]]
    )
    obj = ObjectTrack("box", d, box_pos, geo.yaw_quat(box_yaw), grasp, ("grasp_right", "grasp_left"))
    hand_dist = np.linalg.norm(pos[:, _HANDS[0]] - pos[:, _HANDS[1]], axis=1)
    held = w > 0.99
    info = {"pick_s": i_pick / clip.fps, "put_s": i_put / clip.fps,
            "held_hand_dist": float(np.median(hand_dist[held])) if held.any() else 0.0}  # fmt: skip
    return replace(clip, obj=obj), info

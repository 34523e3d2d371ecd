"""Keyframed interaction segments for the synthesizer: sitting down / standing up, lying down, box lifting.

Each function returns a `gait.Track` (plus object poses where the object moves). Feet that stay on the
floor are solved with leg IK every frame, so they do not slide; hands on a box are solved with arm IK.
"""

from __future__ import annotations

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import gait, ik, skeleton
from physhsi.motion.gait import Track, smoothstep

_Y = np.array([0.0, 1.0, 0.0])
SEAT_CLEARANCE = 0.045  # m, pelvis origin above the seat surface when seated (pelvis sphere 2.5 cm above)
STAND_Z = 0.87
HAND_R = 0.04  # hand sphere radius


def _d(name: str) -> int:
    return constants.DOF_INDEX[name]


def hold(track: Track, seconds: float, fps: float) -> Track:
    """Returns `seconds` of the last frame of `track` repeated (a still pose, zero velocity)."""
    n = max(1, round(seconds * fps))
    return Track(*[np.repeat(getattr(track, f)[-1:], n, axis=0) for f in Track.__dataclass_fields__])


def reverse(track: Track) -> Track:
    """Returns `track` played backwards."""
    return Track(*[getattr(track, f)[::-1].copy() for f in Track.__dataclass_fields__])


def sit_down(fps: float, start: Track, seat_xy: np.ndarray, seat_h: float, seconds: float = 2.0) -> Track:
    """Returns a sit-down segment from the last (standing) frame of `start` to seated with the pelvis over
    `seat_xy` [2] (world) and SEAT_CLEARANCE above the seat height `seat_h` (m); the feet stay planted."""
    n = round(seconds * fps)
    s = np.linspace(0.0, 1.0, n + 1)[1:]
    feet = np.repeat(start.feet_pos[-1:], n, axis=0)
    fyaw = np.repeat(start.feet_yaw[-1:], n, axis=0)
    yaw = float(geo.heading_angle(start.root_quat[-1]))
    p0 = start.root_pos[-1]
    u_h, u_v = smoothstep(s / 0.8), smoothstep((s - 0.15) / 0.85)
    root = np.zeros((n, 3))
    root[:, :2] = p0[:2] + u_h[:, None] * (seat_xy - p0[:2])
    root[:, 2] = p0[2] + u_v * (seat_h + SEAT_CLEARANCE - p0[2])
    lean = np.sin(np.pi * s)
    quat = geo.quat_mul(geo.yaw_quat(np.full(n, yaw)), geo.quat_from_axis_angle(_Y, 0.45 * lean))
    dof = np.repeat(start.dof[-1:], n, axis=0)
    dof[:, _d("abdomen_y")] = 0.35 * lean
    for side in ("right", "left"):
        dof[:, _d(f"{side}_shoulder_y")] = -0.5 * lean - 0.35 * s
        dof[:, _d(f"{side}_elbow")] = -0.35 - 0.5 * s
    track = Track(root, quat, dof, feet, fyaw, np.ones((n, 2), dtype=bool))
    gait.legs_to(track)
    return track


def lie_down(fps: float, seated: Track, bed_h: float, inward: np.ndarray, seconds: float = 3.0) -> Track:
    """Returns a lie-down segment from sitting on a bed edge (last frame of `seated`) to lying on the back
    on a bed whose top is at `bed_h` (m): the pelvis moves by `inward` [2] (world), turns 90 deg right and
    tips back, the legs come up onto the bed. Feet leave the floor (not planted)."""
    n1, n2 = round(0.45 * seconds * fps), round(0.55 * seconds * fps)
    yaw = float(geo.heading_angle(seated.root_quat[-1]))
    q_mid = geo.yaw_quat(np.array(yaw - np.pi / 2))
    q_lie = geo.quat_mul(q_mid, geo.quat_from_axis_angle(_Y, np.array(-np.pi / 2)))
    p0 = seated.root_pos[-1]
    p_mid = np.array([*(p0[:2] + 0.5 * inward), bed_h + 0.05])
    p_lie = np.array([*(p0[:2] + inward), bed_h + 0.105])
    d0 = seated.dof[-1]
    d_mid = np.zeros(constants.NUM_DOFS)
    d_lie = np.zeros(constants.NUM_DOFS)
    for side, sign in (("right", -1.0), ("left", 1.0)):
        d_mid[[_d(f"{side}_hip_y"), _d(f"{side}_knee"), _d(f"{side}_ankle_y")]] = (-1.45, 0.15, 0.25)
        d_mid[[_d(f"{side}_shoulder_x"), _d(f"{side}_shoulder_y"), _d(f"{side}_elbow")]] = (
            sign * 0.3,
            0.15,
            -0.4,
        )
        d_lie[[_d(f"{side}_hip_y"), _d(f"{side}_knee"), _d(f"{side}_ankle_y")]] = (-0.08, 0.12, 0.35)
        d_lie[[_d(f"{side}_shoulder_x"), _d(f"{side}_elbow")]] = (sign * 0.15, -0.25)
    d_lie[_d("neck_y")] = -0.25  # chin towards the chest, head resting on the bed
    parts = []
    for (qa, qb, pa, pb, da, db, m, stagger) in ((seated.root_quat[-1], q_mid, p0, p_mid, d0, d_mid, n1, True),
                                                 (q_mid, q_lie, p_mid, p_lie, d_mid, d_lie, n2, False)):  # fmt: skip
        s = smoothstep(np.linspace(0.0, 1.0, m + 1)[1:])
        # turning onto the bed: legs extend first, the pelvis turns later, so the shins clear the bed edge;
        # lying back: pelvis and hips move together so the legs stay on the mattress
        s_legs, s_turn = (smoothstep(s / 0.6), smoothstep((s - 0.3) / 0.7)) if stagger else (s, s)
        dof = blend_pose(da, db, s_legs)
        root = pa + s[:, None] * (pb - pa)
        quat = geo.slerp(np.broadcast_to(qa, (m, 4)), np.broadcast_to(qb, (m, 4)), s_turn)
        parts.append((root, quat, dof))
    root, quat, dof = (np.concatenate(x) for x in zip(*parts, strict=True))
    bp, bq = skeleton.fk(root, quat, dof)
    feet = bp[:, [constants.BODY_INDEX["right_foot"], constants.BODY_INDEX["left_foot"]]]
    fyaw = geo.heading_angle(bq[:, [constants.BODY_INDEX["right_foot"], constants.BODY_INDEX["left_foot"]]])
    return Track(root, quat, dof, feet, fyaw, np.zeros((root.shape[0], 2), dtype=bool))


def blend_pose(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Returns DoFs [T, 28] blending poses a [28] -> b [28] by weights s [T]: each joint's local rotation
    is slerped (Euler angles interpolate badly near gimbal lock, e.g. a hip flexed 90 deg)."""
    qa, qb = skeleton.dofs_to_local_quats(a), skeleton.dofs_to_local_quats(b)
    shape = (s.size, constants.NUM_BODIES, 4)
    local = geo.slerp(np.broadcast_to(qa, shape), np.broadcast_to(qb, shape), s[:, None])
    return skeleton.local_quats_to_dofs(local)


def box_grasp_points(dims: np.ndarray) -> np.ndarray:
    """Returns the two hand-centre targets [2, 3] (right, left) in the box frame (box +x faces the
    character, so its +y is the character's right): on the side faces, 0.1 m from the near face, hand spheres touching."""
    d, w, _ = dims
    x = d / 2 - 0.10
    y = w / 2 + HAND_R - 0.005  # 5 mm squeeze: the hands press on the sides
    return np.array([[x, y, 0.0], [x, -y, 0.0]])  # box +y is the facing character's right


def _box_frame_to_world(pos: np.ndarray, quat: np.ndarray, local: np.ndarray) -> np.ndarray:
    return pos[:, None, :] + geo.quat_rotate(quat[:, None, :], local[None])


def carry_pose(root: np.ndarray, yaw: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns the carried box pose (centre [T, 3], quat [T, 4]) for pelvis positions [T, 3] and headings
    [T]: in front of the chest, near face 0.13 m ahead of the pelvis, centre 0.12 m above it."""
    fwd = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    pos = root + fwd * (dims[0] / 2 + 0.13) + np.array([0.0, 0.0, 0.12])
    return pos, geo.yaw_quat(yaw + np.pi)


def hands_on_box(track: Track, box_pos: np.ndarray, box_quat: np.ndarray, dims: np.ndarray) -> None:
    """Solves both arms of `track` (in place) so the hands hold the box at `box_grasp_points`."""
    targets = _box_frame_to_world(box_pos, box_quat, box_grasp_points(dims))
    for k, side in enumerate(("right", "left")):
        ik.solve_arm(track.dof, track.root_pos, track.root_quat, side, targets[:, k])


def grasp_pose(stand: Track, dims: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Returns (pelvis position [3], pelvis pitch, abdomen pitch, box floor centre [3]) of the crouch in
    which both hands reach a box standing 0.2 m ahead of the ankles: a grid search preferring the most
    upright pose whose arms and legs reach."""
    yaw = float(geo.heading_angle(stand.root_quat[-1]))
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    feet = stand.feet_pos[-1]
    box = np.array([*(feet[:, :2].mean(axis=0) + fwd[:2] * (dims[0] / 2 + 0.16)), dims[2] / 2])
    zs, ps, as_, bs = np.meshgrid(
        np.linspace(0.35, 0.85, 21),
        np.linspace(0, 1.0, 11),
        np.linspace(0, 1.4, 8),
        np.linspace(0, 0.3, 7),
        indexing="ij",
    )
    z, p, a, b = (x.reshape(-1) for x in (zs, ps, as_, bs))
    n = z.size
    root = np.repeat(stand.root_pos[-1:], n, axis=0) - b[:, None] * fwd
    root[:, 2] = z
    quat = geo.quat_mul(geo.yaw_quat(np.full(n, yaw)), geo.quat_from_axis_angle(_Y, p))
    dof = np.zeros((n, constants.NUM_DOFS))
    dof[:, _d("abdomen_y")] = a
    pos, _ = skeleton.fk(root, quat, dof)
    targets = _box_frame_to_world(
        np.repeat(box[None], n, 0), geo.yaw_quat(np.full(n, yaw + np.pi)), box_grasp_points(dims)
    )
    arm = 0.95 * float(-constants.BODY_OFFSETS[4, 2] - constants.BODY_OFFSETS[5, 2])
    reach = np.ones(n, dtype=bool)
    for k, side in enumerate(("right", "left")):
        reach &= (
            np.linalg.norm(pos[:, constants.BODY_INDEX[f"{side}_upper_arm"]] - targets[:, k], axis=1) < arm
        )
    legs = ik.max_pelvis_height(root[:, :2], quat, [np.repeat(feet[i : i + 1], n, 0) for i in (0, 1)]) >= z
    score = np.where(reach & legs, z - 0.15 * p - 0.1 * a - 0.3 * b, -np.inf)
    i = int(np.argmax(score))
    if not np.isfinite(score[i]):
        raise ValueError(f"box {dims.tolist()} cannot be grasped from the floor by this humanoid")
    return root[i], float(p[i]), float(a[i]), box


def pick_up(
    fps: float, stand: Track, dims: np.ndarray, reach_s: float = 1.3, lift_s: float = 1.5
) -> tuple[Track, np.ndarray, np.ndarray, np.ndarray]:
    """Returns (segment, box centre [T, 3], box quat [T, 4], held mask [T]) of crouching to a box on the
    floor ahead of the last frame of `stand`, grasping its sides and standing up holding it."""
    yaw = float(geo.heading_angle(stand.root_quat[-1]))
    g_root, g_pitch, g_abd, box0 = grasp_pose(stand, dims)
    n1, n2 = round(reach_s * fps), round(lift_s * fps)
    p0 = stand.root_pos[-1]
    s1 = smoothstep(np.linspace(0, 1, n1 + 1)[1:])
    s2 = smoothstep(np.linspace(0, 1, n2 + 1)[1:])
    s = np.concatenate([s1, 1.0 - s2])  # down, then back up
    root = p0 + s[:, None] * (g_root - p0)
    quat = geo.quat_mul(geo.yaw_quat(np.full(s.size, yaw)), geo.quat_from_axis_angle(_Y, g_pitch * s))
    dof = np.repeat(stand.dof[-1:], s.size, axis=0)
    dof[:, _d("abdomen_y")] = g_abd * s
    feet = np.repeat(stand.feet_pos[-1:], s.size, axis=0)
    fyaw = np.repeat(stand.feet_yaw[-1:], s.size, axis=0)
    track = Track(root, quat, dof, feet, fyaw, np.ones((s.size, 2), dtype=bool))
    gait.legs_to(track)
    box_pos = np.repeat(box0[None], s.size, axis=0)
    box_quat = geo.yaw_quat(np.full(s.size, yaw + np.pi))
    carried_pos, _ = carry_pose(root[-1:], np.full(1, yaw), dims)
    # the box moves with the body: its offset from the pelvis blends from the floor grasp to the carry pose
    rel0, rel1 = box0 - root[n1 - 1], carried_pos[0] - root[-1]
    box_pos[n1:] = root[n1:] + rel0 + s2[:, None] * (rel1 - rel0)
    # reaching: arms blend from their standing pose to the grasp solution (solved at the crouch)
    reach = Track(*[getattr(track, f)[:n1].copy() for f in Track.__dataclass_fields__])
    hands_on_box(reach, box_pos[:n1], box_quat[:n1], dims)
    arms = [_d(n) for n in constants.DOF_NAMES if "shoulder" in n or "elbow" in n]
    w = smoothstep(np.linspace(0, 1, n1) / 0.9)[:, None]
    track.dof[:n1, arms] = (1 - w) * stand.dof[-1, arms] + w * reach.dof[:, arms]
    lift = Track(*[getattr(track, f)[n1:].copy() for f in Track.__dataclass_fields__])
    hands_on_box(lift, box_pos[n1:], box_quat[n1:], dims)
    track.dof[n1:] = lift.dof
    held = np.zeros(s.size, dtype=bool)
    held[n1 - 1 :] = True
    return track, box_pos, box_quat, held

"""Constants of the 15-body, 28-DoF AMP humanoid: body tree, geoms, joints, gains and action scaling.

This is the ONE module that holds body / DoF indices; everything else imports them from here. Values follow
the public AMP humanoid facts collected in `shared/docs/reference/method.md` sections 1.1-1.3 (geometry in
metres, densities in kg/m^3, angles in rad, gains in N·m/rad and N·m·s/rad, torques in N·m).
Each 3-DoF joint is three hinges about the body's x, y, z axes (local rotation Rx @ Ry @ Rz); elbows and
knees are single y hinges. DoF order == actuator order == action order == the joint tree order below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BODY_NAMES: tuple[str, ...] = (
    "pelvis",
    "torso",
    "head",
    "right_upper_arm",
    "right_lower_arm",
    "right_hand",
    "left_upper_arm",
    "left_lower_arm",
    "left_hand",
    "right_thigh",
    "right_shin",
    "right_foot",
    "left_thigh",
    "left_shin",
    "left_foot",
)
NUM_BODIES = len(BODY_NAMES)
PARENTS: tuple[int, ...] = (-1, 0, 1, 1, 3, 4, 1, 6, 7, 0, 9, 10, 0, 12, 13)
BODY_INDEX: dict[str, int] = {name: i for i, name in enumerate(BODY_NAMES)}

# Body origin in the parent body frame (m), standing default pose (all DoFs 0, arms hanging down).
BODY_OFFSETS: np.ndarray = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.236151],
        [0.0, 0.0, 0.223894],
        [-0.02405, -0.18311, 0.24350],
        [0.0, 0.0, -0.274788],
        [0.0, 0.0, -0.258947],
        [-0.02405, 0.18311, 0.24350],
        [0.0, 0.0, -0.274788],
        [0.0, 0.0, -0.258947],
        [0.0, -0.084887, 0.0],
        [0.0, 0.0, -0.421546],
        [0.0, 0.0, -0.409870],
        [0.0, 0.084887, 0.0],
        [0.0, 0.0, -0.421546],
        [0.0, 0.0, -0.409870],
    ]
)
ROOT_HEIGHT = 0.89  # m, pelvis height of the default standing pose


@dataclass(frozen=True)
class GeomSpec:
    """One collision geom: kind 'sphere' (size=(r,)), 'capsule' (size=(r,), fromto) or 'box' (half sizes)."""

    body: str
    name: str
    kind: str
    size: tuple[float, ...]
    density: float
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fromto: tuple[float, float, float, float, float, float] | None = None


def _limb(side: str, sign: float) -> list[GeomSpec]:
    clav_a, clav_b = (-0.0060, sign * 0.0458, 0.2288), (-0.0168, sign * 0.1282, 0.2376)
    return [
        GeomSpec("torso", f"{side}_clavicle", "capsule", (0.045,), 1100.0, fromto=(*clav_a, *clav_b)),
        GeomSpec(
            f"{side}_upper_arm",
            f"{side}_upper_arm",
            "capsule",
            (0.045,),
            982.0,
            fromto=(0, 0, -0.05, 0, 0, -0.23),
        ),
        GeomSpec(
            f"{side}_lower_arm",
            f"{side}_lower_arm",
            "capsule",
            (0.04,),
            1056.0,
            fromto=(0, 0, -0.0525, 0, 0, -0.1875),
        ),
        GeomSpec(f"{side}_hand", f"{side}_hand", "sphere", (0.04,), 1865.0),
        GeomSpec(
            f"{side}_thigh", f"{side}_thigh", "capsule", (0.055,), 1269.0, fromto=(0, 0, -0.06, 0, 0, -0.36)
        ),
        GeomSpec(
            f"{side}_shin", f"{side}_shin", "capsule", (0.05,), 1014.0, fromto=(0, 0, -0.045, 0, 0, -0.355)
        ),
        GeomSpec(
            f"{side}_foot", f"{side}_foot", "box", (0.0885, 0.045, 0.0275), 1141.0, pos=(0.045, 0.0, -0.0225)
        ),
    ]


GEOMS: tuple[GeomSpec, ...] = (
    GeomSpec("pelvis", "pelvis", "sphere", (0.09,), 2226.0, pos=(0.0, 0.0, 0.07)),
    GeomSpec("pelvis", "upper_waist", "sphere", (0.07,), 2226.0, pos=(0.0, 0.0, 0.205)),
    GeomSpec("torso", "torso", "sphere", (0.11,), 1794.0, pos=(0.0, 0.0, 0.12)),
    GeomSpec("head", "head", "sphere", (0.095,), 1081.0, pos=(0.0, 0.0, 0.175)),
    *_limb("right", -1.0),
    *_limb("left", 1.0),
)
TOTAL_MASS = 48.89  # kg, what the geoms and densities above add up to


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint: its child body, DoF slice, kind ('sphere' = 3 hinges x,y,z; 'hinge' = 1 axis)."""

    name: str
    body: str
    dofs: slice
    kind: str
    axes: tuple[str, ...]
    lower_deg: tuple[float, ...]
    upper_deg: tuple[float, ...]
    kp: float
    kd: float
    armature: float
    torque: float


def _sphere(name: str, body: str, start: int, lo: tuple, hi: tuple, gains: tuple) -> JointSpec:
    return JointSpec(name, body, slice(start, start + 3), "sphere", ("x", "y", "z"), lo, hi, *gains)


def _hinge(name: str, body: str, start: int, lo: float, hi: float, gains: tuple) -> JointSpec:
    return JointSpec(name, body, slice(start, start + 1), "hinge", ("y",), (lo,), (hi,), *gains)


# gains = (kp, kd, armature, torque limit)
JOINTS: tuple[JointSpec, ...] = (
    _sphere("abdomen", "torso", 0, (-60, -60, -50), (60, 90, 50), (1000, 100, 0.02, 200)),
    _sphere("neck", "head", 3, (-50, -40, -45), (50, 60, 45), (100, 10, 0.01, 50)),
    _sphere("right_shoulder", "right_upper_arm", 6, (-180, -180, -90), (45, 60, 90), (400, 40, 0.02, 100)),
    _hinge("right_elbow", "right_lower_arm", 9, -160, 0, (300, 30, 0.01, 70)),
    _sphere("left_shoulder", "left_upper_arm", 10, (-45, -180, -90), (180, 60, 90), (400, 40, 0.02, 100)),
    _hinge("left_elbow", "left_lower_arm", 13, -160, 0, (300, 30, 0.01, 70)),
    _sphere("right_hip", "right_thigh", 14, (-60, -140, -60), (15, 60, 35), (500, 50, 0.02, 200)),
    _hinge("right_knee", "right_shin", 17, 0, 160, (500, 50, 0.02, 150)),
    _sphere("right_ankle", "right_foot", 18, (-30, -55, -40), (30, 55, 40), (400, 40, 0.01, 90)),
    _sphere("left_hip", "left_thigh", 21, (-15, -140, -35), (60, 60, 60), (500, 50, 0.02, 200)),
    _hinge("left_knee", "left_shin", 24, 0, 160, (500, 50, 0.02, 150)),
    _sphere("left_ankle", "left_foot", 25, (-30, -55, -40), (30, 55, 40), (400, 40, 0.01, 90)),
)
NUM_DOFS = 28
NUM_JOINTS = len(JOINTS)
SPHERE_JOINTS: tuple[int, ...] = tuple(i for i, j in enumerate(JOINTS) if j.kind == "sphere")
HINGE_JOINTS: tuple[int, ...] = tuple(i for i, j in enumerate(JOINTS) if j.kind == "hinge")
DOF_NAMES: tuple[str, ...] = tuple(
    j.name if j.kind == "hinge" else f"{j.name}_{a}" for j in JOINTS for a in j.axes
)
DOF_INDEX: dict[str, int] = {name: i for i, name in enumerate(DOF_NAMES)}
# DoF index of the first hinge of each joint and the body each DoF moves.
DOF_BODY: tuple[int, ...] = tuple(BODY_INDEX[j.body] for j in JOINTS for _ in j.axes)


def _per_dof(attr: str) -> np.ndarray:
    return np.array([getattr(j, attr) for j in JOINTS for _ in j.axes], dtype=np.float64)


DOF_LOWER: np.ndarray = np.deg2rad([lo for j in JOINTS for lo in j.lower_deg])
DOF_UPPER: np.ndarray = np.deg2rad([hi for j in JOINTS for hi in j.upper_deg])
KP: np.ndarray = _per_dof("kp")
KD: np.ndarray = _per_dof("kd")
ARMATURE: np.ndarray = _per_dof("armature")
TORQUE_LIMIT: np.ndarray = _per_dof("torque")


def _action_offset_scale() -> tuple[np.ndarray, np.ndarray]:
    """Returns (offset, scale) [28] so that PD target = offset + scale * action, action in [-1, 1].

    As ASE `_build_pd_action_offset_scale`: 3-DoF joints get offset 0 and scale min(1.2 * max |limit|, pi)
    shared by their three DoFs; 1-DoF joints get offset = mid-range and scale = 0.7 * range.
    """
    offset = np.zeros(NUM_DOFS)
    scale = np.zeros(NUM_DOFS)
    for j in JOINTS:
        lo, hi = DOF_LOWER[j.dofs], DOF_UPPER[j.dofs]
        if j.kind == "sphere":
            scale[j.dofs] = min(1.2 * float(np.max(np.maximum(np.abs(lo), np.abs(hi)))), math.pi)
        else:
            offset[j.dofs] = 0.5 * (lo + hi)
            scale[j.dofs] = 0.7 * (hi - lo)
    return offset, scale


ACTION_OFFSET, ACTION_SCALE = _action_offset_scale()

KEY_BODIES: tuple[str, ...] = ("right_hand", "left_hand", "right_foot", "left_foot")
KEY_BODY_IDS: tuple[int, ...] = tuple(BODY_INDEX[b] for b in KEY_BODIES)
# Bodies allowed to touch the ground: the feet walk on it; hands are exempt from the fall test too
# (carrying, pushing up from a bed) as in the InterPhys early-termination rule.
CONTACT_BODIES: tuple[str, ...] = ("right_foot", "left_foot", "right_hand", "left_hand")
TERMINATION_EXEMPT_IDS: tuple[int, ...] = tuple(BODY_INDEX[b] for b in CONTACT_BODIES)
TERMINATION_BODY_IDS: tuple[int, ...] = tuple(i for i in range(NUM_BODIES) if i not in TERMINATION_EXEMPT_IDS)
HEAD_ID = BODY_INDEX["head"]
PELVIS_ID = BODY_INDEX["pelvis"]
HAND_IDS: tuple[int, int] = (BODY_INDEX["right_hand"], BODY_INDEX["left_hand"])

# qpos / qvel layout of the humanoid inside every physhsi model (it is always the first body).
ROOT_QPOS = slice(0, 7)  # pos xyz, quat wxyz
DOF_QPOS = slice(7, 7 + NUM_DOFS)
ROOT_QVEL = slice(0, 6)  # world linear velocity, body-local angular velocity (MuJoCo free joint)
DOF_QVEL = slice(6, 6 + NUM_DOFS)
HUMANOID_NQ = 7 + NUM_DOFS
HUMANOID_NV = 6 + NUM_DOFS


def standing_action() -> np.ndarray:
    """Returns the action [28] whose PD targets are the default pose (all DoFs 0)."""
    return (np.zeros(NUM_DOFS) - ACTION_OFFSET) / ACTION_SCALE

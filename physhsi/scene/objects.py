"""`SceneObject`: one piece of furniture or a box, in its own object frame, ready to place into MuJoCo.

Object frame: z up, metres, origin on the floor under the object's footprint centre, facing +x (the
direction a person sitting on it looks; backrests and headboards lie toward -x). Every target is in this
frame; the environment maps it to the world with the object's pose: `p_world = R_obj @ (s * p) + t_obj`
for sizes, and `Targets.scaled(s)` keeps the hip offset above the surface unscaled.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import trimesh

from physhsi.scene.parts import Part, _fmt

Vec3 = tuple[float, float, float]

HIP_ABOVE_SURFACE = 0.10  # m, pelvis height above a seat/mattress surface (TokenHSI sit target = top + 0.1)
HEAD_ABOVE_SURFACE = 0.10  # m, head body origin above the mattress/pillow when lying on the back
SIT_CATEGORIES = ("chair", "armchair", "table", "low_stool", "high_stool", "sofa")
LIE_CATEGORIES = ("sofa", "bed")
CATEGORIES = (*SIT_CATEGORIES, "bed", "box")


def _v3(v: Any) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _scale_point(p: Vec3 | None, s: float, lift: float) -> Vec3 | None:
    """Scales a target that sits `lift` above a surface: the surface point scales, the lift does not."""
    if p is None:
        return None
    return (p[0] * s, p[1] * s, (p[2] - lift) * s + lift)


# The target fields an object must have to serve a task; carry boxes get theirs when they are placed.
TASK_TARGET_FIELDS: dict[str, tuple[str, ...]] = {"sit": ("sit",), "lie": ("lie_hip", "lie_head")}


@dataclass(frozen=True)
class Targets:
    """Interaction targets in the object frame (metres).

    sit: pelvis target [3] = seat surface point + HIP_ABOVE_SURFACE in z; seat_height: that surface z.
    lie_hip / lie_head: pelvis and head-body targets [3] when lying on the back (head toward the
    headboard or pillow). grasp_points / grasp_normals: two box side-centre points [2][3] and their
    outward unit normals [2][3] (boxes only).
    """

    sit: Vec3 | None = None
    seat_height: float | None = None
    lie_hip: Vec3 | None = None
    lie_head: Vec3 | None = None
    grasp_points: tuple[Vec3, Vec3] | None = None
    grasp_normals: tuple[Vec3, Vec3] | None = None

    def missing(self, task: str) -> tuple[str, ...]:
        """Returns the fields `task` ('sit' | 'lie' | 'carry') needs that are None here (empty: all there)."""
        return tuple(name for name in TASK_TARGET_FIELDS.get(task, ()) if getattr(self, name) is None)

    def scaled(self, s: float) -> Targets:
        """Returns the targets of the object uniformly scaled by `s` about its origin."""
        grasp = None
        if self.grasp_points is not None:
            a, b = self.grasp_points
            grasp = (_v3(np.asarray(a) * s), _v3(np.asarray(b) * s))
        return Targets(
            sit=_scale_point(self.sit, s, HIP_ABOVE_SURFACE),
            seat_height=None if self.seat_height is None else self.seat_height * s,
            lie_hip=_scale_point(self.lie_hip, s, HIP_ABOVE_SURFACE),
            lie_head=_scale_point(self.lie_head, s, HEAD_ABOVE_SURFACE),
            grasp_points=grasp,
            grasp_normals=self.grasp_normals,
        )

    def to_dict(self) -> dict[str, Any]:
        """Returns a JSON-ready dict; absent targets are null."""

        def lst(v: Any) -> Any:
            return None if v is None else np.asarray(v, dtype=float).round(6).tolist()

        return {
            "sit": lst(self.sit),
            "seat_height": None if self.seat_height is None else round(float(self.seat_height), 6),
            "lie_hip": lst(self.lie_hip),
            "lie_head": lst(self.lie_head),
            "grasp_points": lst(self.grasp_points),
            "grasp_normals": lst(self.grasp_normals),
        }


@dataclass(frozen=True, eq=False)
class SceneObject:
    """A scene object: collision parts, visual mesh, physical properties and targets (object frame).

    mass kg; com [3] m; inertia (ixx, iyy, izz, ixy, ixz, iyz) kg m^2 about the com, object axes;
    bbox_min / bbox_max [3] m (collision and visual together); params: generator or import settings.
    Compare objects with `fingerprint()` (geometry + targets), not `==`.
    """

    category: str
    name: str
    parts: tuple[Part, ...]
    visual: trimesh.Trimesh = field(repr=False)
    mass: float
    com: Vec3
    inertia: tuple[float, float, float, float, float, float]
    bbox_min: Vec3
    bbox_max: Vec3
    targets: Targets
    density: float = 500.0
    params: tuple[tuple[str, Any], ...] = ()
    source: str = "procedural"

    @property
    def size(self) -> np.ndarray:
        """Returns the bounding-box extents [3] in metres."""
        return np.asarray(self.bbox_max) - np.asarray(self.bbox_min)

    def fingerprint(self) -> str:
        """Returns a short hex digest of the rounded geometry and targets (identity of an instance)."""
        blob = json.dumps(
            {"c": self.category, "p": [p.to_dict() for p in self.parts], "t": self.targets.to_dict()},
            sort_keys=True,
        )
        return hashlib.sha1(blob.encode()).hexdigest()[:16]

    def scaled(self, s: float) -> SceneObject:
        """Returns the object uniformly scaled by `s` (> 0) about its floor origin; mass scales by s^3."""
        if not s > 0:
            raise ValueError(f"scale must be > 0, got {s}")
        visual = self.visual.copy()
        visual.apply_scale(s)
        return replace(
            self,
            parts=tuple(p.scaled(s) for p in self.parts),
            visual=visual,
            mass=self.mass * s**3,
            com=_v3(np.asarray(self.com) * s),
            inertia=tuple(i * s**5 for i in self.inertia),  # type: ignore[arg-type]
            bbox_min=_v3(np.asarray(self.bbox_min) * s),
            bbox_max=_v3(np.asarray(self.bbox_max) * s),
            targets=self.targets.scaled(s),
        )

    def mjcf_assets(self, name: str, scale: float = 1.0) -> str:
        """Returns the `<mesh>` assets (inline vertices) the body of `mjcf_body(name, scale=scale)` needs."""
        return "".join(p.mesh_asset_xml(f"{name}_m{i}", scale) for i, p in enumerate(self.parts))

    def mjcf_body(
        self,
        name: str,
        pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
        scale: float = 1.0,
        free: bool = False,
    ) -> str:
        """Returns a MuJoCo `<body>` XML string with the collision geoms.

        Static (welded to its parent) unless `free`, which adds a freejoint `{name}_free` and an explicit
        `<inertial>` (mass scale^3, inertia scale^5). Mesh geoms reference `{name}_m{i}` assets from
        `mjcf_assets(name, scale)`; primitive geoms are named `{name}_g{i}`.
        """
        geoms = []
        for i, p in enumerate(self.parts):
            gname = f"{name}_m{i}" if p.kind == "mesh" else f"{name}_g{i}"
            geoms.append(p.geom_xml(gname, scale, _rgba(p.role, self.category)))
        head = f'<body name="{name}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">'
        if free:
            s = scale
            inertia = np.asarray(self.inertia) * s**5
            head += (
                f'<freejoint name="{name}_free"/>'
                f'<inertial pos="{_fmt(np.asarray(self.com) * s)}" mass="{self.mass * s**3:.6g}" '
                f'fullinertia="{_fmt(inertia)}"/>'
            )
        return head + "".join(geoms) + "</body>"

    def standalone_xml(
        self, name: str = "obj", scale: float = 1.0, floor: bool = True, free: bool = False
    ) -> str:
        """Returns a complete MJCF model: this object at the origin (+ a floor plane), for checks/previews."""
        floor_xml = '<geom name="floor" type="plane" size="20 20 0.1" rgba="0.8 0.8 0.8 1"/>' if floor else ""
        return (
            f'<mujoco model="{name}"><option timestep="0.002"/>'
            f"<asset>{self.mjcf_assets(name, scale)}</asset><worldbody>{floor_xml}"
            f"{self.mjcf_body(name, scale=scale, free=free)}</worldbody></mujoco>"
        )

    def describe(self) -> dict[str, Any]:
        """Returns a short JSON-ready summary (name, category, size, mass, targets)."""
        return {
            "name": self.name,
            "category": self.category,
            "size": self.size.round(3).tolist(),
            "mass": round(self.mass, 3),
            "parts": len(self.parts),
            **self.targets.to_dict(),
        }


_ROLE_RGBA = {
    "seat": "0.75 0.45 0.25 1",
    "mattress": "0.85 0.85 0.95 1",
    "pillow": "0.95 0.95 0.95 1",
    "cushion": "0.55 0.35 0.6 1",
}


def _rgba(role: str, category: str) -> str:
    if category == "box":
        return "0.8 0.6 0.3 1"
    return _ROLE_RGBA.get(role, "0.55 0.4 0.3 1")

"""Collision parts of a scene object: MuJoCo primitives (box, cylinder, capsule) or convex mesh pieces.

A `Part` is expressed in the object frame (z up, metres, origin on the floor under the object, facing +x).
Sizes follow MuJoCo's `size` semantics: box = half extents (3), cylinder/capsule = (radius, half length),
with the cylinder/capsule axis along the part's local z. Mesh parts hold convex vertices in the part frame;
MuJoCo collides every mesh geom as its convex hull, so each mesh part must already be (nearly) convex.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

PRIMITIVE_KINDS = ("box", "cylinder", "capsule")
PART_KINDS = (*PRIMITIVE_KINDS, "mesh")
_SIZE_LEN = {"box": 3, "cylinder": 2, "capsule": 2}


def _fmt(values: Any) -> str:
    """Space-separated floats with 6 decimals (MJCF attribute text)."""
    return " ".join(f"{float(v):.6g}" for v in np.asarray(values, dtype=float).ravel())


def quat_to_matrix(quat: tuple[float, float, float, float] | np.ndarray) -> np.ndarray:
    """Returns the 3x3 rotation matrix of a unit wxyz quaternion."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def axis_angle_quat(axis: tuple[float, float, float], angle: float) -> tuple[float, float, float, float]:
    """Returns the wxyz quaternion rotating by `angle` radians about `axis`."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    s = np.sin(angle / 2.0)
    return (float(np.cos(angle / 2.0)), float(a[0] * s), float(a[1] * s), float(a[2] * s))


@dataclass(frozen=True)
class Part:
    """One collision geom in the object frame.

    kind: box | cylinder | capsule | mesh. size: MuJoCo size tuple in metres (empty for meshes).
    pos [3] m and quat [4] wxyz place the part frame in the object frame. vertices [V, 3] m (mesh only)
    are in the part frame. role labels the part for previews and targets (seat, back, leg, mattress, ...).
    """

    kind: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: np.ndarray | None = field(default=None, compare=False)
    role: str = ""

    def __post_init__(self) -> None:
        if self.kind not in PART_KINDS:
            raise ValueError(f"part kind {self.kind!r} not in {PART_KINDS}")
        if self.kind == "mesh":
            if self.vertices is None or np.asarray(self.vertices).ndim != 2 or len(self.vertices) < 4:
                raise ValueError("a mesh part needs vertices [V>=4, 3]")
        elif len(self.size) != _SIZE_LEN[self.kind] or min(self.size) <= 0:
            raise ValueError(f"{self.kind} part needs {_SIZE_LEN[self.kind]} positive sizes, got {self.size}")

    def scaled(self, s: float) -> Part:
        """Returns this part uniformly scaled by `s` about the object origin."""
        verts = None if self.vertices is None else np.asarray(self.vertices) * s
        return Part(
            self.kind,
            tuple(v * s for v in self.size),
            (self.pos[0] * s, self.pos[1] * s, self.pos[2] * s),
            self.quat,
            verts,
            self.role,
        )

    def local_mesh(self) -> trimesh.Trimesh:
        """Returns the part's surface as a triangle mesh in the part frame (metres)."""
        if self.kind == "box":
            return trimesh.creation.box(extents=[2 * v for v in self.size])
        if self.kind == "cylinder":
            return trimesh.creation.cylinder(radius=self.size[0], height=2 * self.size[1], sections=24)
        if self.kind == "capsule":
            return trimesh.creation.capsule(radius=self.size[0], height=2 * self.size[1], count=[12, 12])
        return trimesh.convex.convex_hull(np.asarray(self.vertices, dtype=float))

    def transform(self) -> np.ndarray:
        """Returns the 4x4 homogeneous transform part frame -> object frame."""
        t = np.eye(4)
        t[:3, :3] = quat_to_matrix(self.quat)
        t[:3, 3] = self.pos
        return t

    def mesh(self) -> trimesh.Trimesh:
        """Returns the part's surface mesh in the object frame (metres)."""
        m = self.local_mesh()
        m.apply_transform(self.transform())
        return m

    def geom_xml(self, name: str, scale: float = 1.0, rgba: str = "0.6 0.5 0.4 1", extra: str = "") -> str:
        """Returns one MJCF `<geom>` element; mesh parts reference the asset called `name`."""
        pos = _fmt(np.asarray(self.pos) * scale)
        attrs = f'name="{name}" pos="{pos}" quat="{_fmt(self.quat)}" rgba="{rgba}"'
        if self.kind == "mesh":
            return f'<geom type="mesh" mesh="{name}" {attrs}{extra}/>'
        size = _fmt(np.asarray(self.size) * scale)
        return f'<geom type="{self.kind}" size="{size}" {attrs}{extra}/>'

    def mesh_asset_xml(self, name: str, scale: float = 1.0) -> str:
        """Returns the MJCF `<mesh>` asset (vertices inline) for a mesh part; '' for primitives."""
        if self.kind != "mesh":
            return ""
        verts = np.asarray(self.vertices, dtype=float) * scale
        return f'<mesh name="{name}" vertex="{_fmt(verts)}"/>'

    def to_dict(self) -> dict[str, Any]:
        """Returns a JSON-ready dict (lists of floats) of this part."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "pos": list(self.pos),
            "quat": list(self.quat),
            "role": self.role,
        }
        if self.kind == "mesh":
            d["vertices"] = np.asarray(self.vertices, dtype=float).round(6).tolist()
        else:
            d["size"] = list(self.size)
        return d


def box_part(
    center: tuple[float, float, float],
    half: tuple[float, float, float],
    role: str = "",
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
) -> Part:
    """Returns a box part centred at `center` with half extents `half` (metres, object frame)."""
    return Part("box", tuple(float(h) for h in half), _vec3(center), quat, None, role)


def cylinder_part(center: tuple[float, float, float], radius: float, half_len: float, role: str = "") -> Part:
    """Returns a vertical (z-axis) cylinder part centred at `center` (metres, object frame)."""
    return Part("cylinder", (float(radius), float(half_len)), _vec3(center), (1.0, 0.0, 0.0, 0.0), None, role)


def _vec3(v: tuple[float, float, float] | np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def rotate_part_z(part: Part, yaw: float) -> Part:
    """Returns `part` turned by `yaw` rad about the object z axis (through the origin)."""
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pos = _vec3(rz @ np.asarray(part.pos))
    if part.kind == "mesh" and part.quat == (1.0, 0.0, 0.0, 0.0):
        # Turning the vertices keeps an identity part frame (what the importer produces).
        return Part("mesh", (), pos, part.quat, np.asarray(part.vertices) @ rz.T, part.role)
    quat = _quat_mul(axis_angle_quat((0.0, 0.0, 1.0), yaw), part.quat)
    return Part(part.kind, part.size, pos, quat, part.vertices, part.role)


def _quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Returns the wxyz product a * b."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )

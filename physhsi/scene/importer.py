"""Import a user mesh (OBJ/STL/PLY/GLB/...) as a `SceneObject` with collision parts and automatic targets.

Steps: load + validate (`meshcheck`) -> up axis and units (`orient.infer_orientation`: +-x/+-y/+-z x
m/cm/mm/inch/arbitrary scored against the category's size priors and mesh evidence; --up / --units
override) -> centre (footprint centre at the origin, lowest point on the floor) -> collision =
`convex_parts` (bounded; MuJoCo-rejected hull pieces become principal-axes plates) -> facing -> targets by ray casts.
The whole import runs under a CPU-time budget (`meshcheck.IMPORT_BUDGET_S`, checked after loading, for
each candidate up axis, between components, after the collision parts, the facing and the mass
properties), and each stage's failure line says what to change.

Facing convention: the object frame faces +x, the direction a seated person looks (backrest/headboard at
-x). `facing` names that direction in the file's frame after the up-axis fix (+x, -x, +y, -y); `auto`
finds the backrest or headboard from the height map (the tall geometry around the seat, armrests cancel)
and turns the object so it lies toward -x; objects without a back (stools, tables, boxes) keep their axes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.scene.build import assemble, parts_xml
from physhsi.scene.decompose import MIN_THICKNESS, convex_parts
from physhsi.scene.meshcheck import Budget, load_mesh
from physhsi.scene.objects import CATEGORIES, LIE_CATEGORIES, SIT_CATEGORIES, SceneObject
from physhsi.scene.orient import UNITS, UP_ALIASES, UP_AXES, Orientation, infer_orientation, up_rotation
from physhsi.scene.parts import Part, box_part, quat_to_matrix, rotate_part_z
from physhsi.scene.targets import (
    HeightMap,
    back_direction,
    compile_collision_model,
    height_map,
    largest_plateau,
    seat_point,
)

__all__ = ["FACINGS", "centre_on_floor", "import_mesh", "load_mesh"]
FACINGS = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}
Report = Callable[[str], None]


def centre_on_floor(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Returns a copy translated so the xy bbox centre is at the origin and the lowest point at z = 0."""
    out = mesh.copy()
    lo, hi = out.bounds
    out.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return out


@dataclass(frozen=True)
class _Pose:
    """A candidate pose of the mesh (z-up, on the floor) with its collision parts and top surface."""

    mesh: trimesh.Trimesh
    parts: list[Part]
    hm: HeightMap
    mask: np.ndarray | None

    @classmethod
    def of(cls, mesh: trimesh.Trimesh, parts: list[Part]) -> _Pose:
        """Returns the pose of `mesh` (z up, on the floor) with its compiled `parts` and top height map."""
        model, data = compile_collision_model(parts_xml(parts))
        lo, hi = mesh.bounds
        hm = height_map(model, data, lo, hi, max_cells=48)
        return cls(mesh, parts, hm, largest_plateau(hm))

    def turned(self, yaw: float) -> _Pose:
        """Returns this pose turned by `yaw` (a multiple of 90 deg) about z; parts turn without re-voxelizing."""
        rot = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
        mesh = self.mesh.copy()
        mesh.apply_transform(rot)
        return _Pose(mesh, [rotate_part_z(p, yaw) for p in self.parts], self.hm, None)


def _as_box(part: Part) -> Part:
    """Returns the principal-axes bounding box of mesh `part` (object frame, m), at least MIN_THICKNESS
    thick, as a box part: for hulls MuJoCo rejects as too thin, a tilted sliver becomes a tilted plate
    (not its axis-aligned bounding cube) with a plate's mass."""
    pts = np.asarray(part.vertices, dtype=float) @ quat_to_matrix(part.quat).T + np.asarray(part.pos)
    centre = pts.mean(axis=0)
    axes = np.linalg.svd(pts - centre, full_matrices=False)[2]  # rows: principal directions
    if np.linalg.det(axes) < 0:
        axes[2] *= -1.0
    local = (pts - centre) @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    w, x, y, z = (float(q) for q in geo.matrix_to_quat(axes.T))
    half = np.maximum((hi - lo) / 2, MIN_THICKNESS / 2)
    return box_part(tuple(centre + ((lo + hi) / 2) @ axes), tuple(half), part.role or "hull", (w, x, y, z))


def checked_parts(parts: Sequence[Part], path: str | Path, pitch: float) -> list[Part]:
    """Returns `parts` if MuJoCo compiles them, else with every mesh part replaced by its bounding box;
    DataError naming `path` when there are no parts or MuJoCo still refuses them."""
    if not parts:
        raise DataError(
            f"{path}: no collision geometry at --pitch {pitch:g} m (the mesh is thinner than a voxel)"
        )
    try:
        compile_collision_model(parts_xml(parts))
        return list(parts)
    except ValueError:  # MuJoCo: 'mesh volume is too small' and kin for near-degenerate hulls
        boxed = [_as_box(p) if p.kind == "mesh" else p for p in parts]
    try:
        compile_collision_model(parts_xml(boxed))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: MuJoCo rejected the collision geometry ({first})") from exc
    return boxed


def auto_facing(pose: _Pose) -> float:
    """Returns the yaw (rad) that turns the detected backrest/headboard toward -x (0 when none is found)."""
    if pose.mask is None:
        return 0.0
    x, y, z = seat_point(pose.hm, pose.mask)
    back = back_direction(pose.hm, (x, y), z)
    if back is None:
        return 0.0
    # Snap to the nearest axis so imported furniture stays axis aligned.
    quarter = round(math.atan2(back[1], back[0]) / (math.pi / 2))
    return float(np.angle(np.exp(1j * (math.pi - quarter * math.pi / 2))))


def _check_options(category: str, units: str, up: str, facing: str) -> None:
    """Raises DataError naming the option when a category / units / up / facing value is unknown."""
    if category not in CATEGORIES:
        raise DataError(f"--category: expected one of {list(CATEGORIES)}, got {category!r}")
    if facing != "auto" and facing not in FACINGS:
        raise DataError(f"--facing: expected one of {[*FACINGS, 'auto']}, got {facing!r}")
    if up != "auto" and UP_ALIASES.get(up, up) not in UP_AXES:
        raise DataError(f"--up: expected one of {[*UP_AXES, 'y', 'z', 'auto']}, got {up!r}")
    if units != "auto" and units not in UNITS:
        raise DataError(f"--units: expected one of {[*UNITS, 'auto']}, got {units!r}")


def orient_mesh(mesh: trimesh.Trimesh, o: Orientation) -> trimesh.Trimesh:
    """Returns a copy of `mesh` rotated so `o.up` is +z, scaled to metres and centred on the floor."""
    out = mesh.copy()
    rot = np.eye(4)
    rot[:3, :3] = up_rotation(o.up)
    out.apply_transform(rot)
    out.apply_scale(o.scale)
    return centre_on_floor(out)


def import_mesh(
    path: str | Path,
    category: str,
    units: str = "auto",
    up: str = "auto",
    facing: str = "auto",
    name: str | None = None,
    pitch: float = 0.02,
    density: float = 300.0,
    report: Report | None = None,
) -> SceneObject:
    """Returns a SceneObject (metres, z up, facing +x) from the mesh file `path` (steps: module docstring).

    `report` receives the one-line orientation choice and, prefixed 'warning:', an implausible-size note.
    """
    _check_options(category, units, up, facing)
    budget = Budget(path)
    mesh = load_mesh(path)
    budget.check("loading")
    o = infer_orientation(mesh, category, up, units, budget=budget)
    if report is not None:
        report(f"{path}: {o.why}")
        if o.warning:
            report(f"warning: {path}: {o.warning}")
    budget.check("orientation")
    placed = orient_mesh(mesh, o)
    parts = checked_parts(convex_parts(placed, pitch, budget=budget), path, pitch)
    budget.check("collision decomposition")
    pose = _Pose.of(placed, parts)
    budget.check("facing")
    if facing != "auto":
        yaw = -FACINGS[facing]
    else:
        yaw = auto_facing(pose) if category in SIT_CATEGORIES or category in LIE_CATEGORIES else 0.0
    if abs(yaw) > 1e-9:
        pose = pose.turned(yaw)
    budget.check("targets")
    params = (
        ("facing_yaw", round(yaw, 6)), ("orient_score", round(o.score, 3)), ("pitch", pitch),
        ("unit_scale", o.scale), ("units", o.unit), ("up", o.up),
    )  # fmt: skip
    obj_name = name or Path(path).stem
    return assemble(category, obj_name, pose.parts, pose.mesh, density, params, str(path), budget)

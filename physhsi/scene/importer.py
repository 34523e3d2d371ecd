"""Import a user mesh (OBJ/STL/PLY/GLB/...) as a `SceneObject` with collision parts and automatic targets.

Steps: load -> units (m | cm | mm | auto) -> up axis (z | y | auto) -> centre (footprint centre at the
origin, lowest point on the floor) -> collision = `convex_parts` -> facing -> targets by ray casts.

Facing convention: the object frame faces +x, the direction a seated person looks (backrest/headboard at
-x). `facing` names that direction in the file's frame after the up-axis fix (+x, -x, +y, -y); `auto`
finds the backrest or headboard from the height map (the tall geometry around the seat, armrests cancel)
and turns the object so it lies toward -x; objects without a back (stools, tables, boxes) keep their axes.
Auto units pick the unit that makes the largest extent closest to 1 m (within 0.2-4 m). Auto up picks,
between z-up and y-up, the pose that covers its footprint seen from above and has its seat/mattress at a
height typical of the category (`_Pose.up_score`); pass --up explicitly when a mesh defeats it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from physhsi.errors import DataError
from physhsi.scene.build import assemble, parts_xml
from physhsi.scene.decompose import convex_parts
from physhsi.scene.objects import CATEGORIES, LIE_CATEGORIES, SIT_CATEGORIES, SceneObject
from physhsi.scene.parts import Part, rotate_part_z
from physhsi.scene.targets import (
    HeightMap,
    back_direction,
    compile_collision_model,
    height_map,
    largest_plateau,
    seat_point,
)

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
FACINGS = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}
PLAUSIBLE_EXTENT = (0.2, 4.0)  # m, largest extent of a piece of furniture or a box


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """Returns the mesh in `path` (all geometry merged); raises DataError for missing/empty/broken files."""
    p = Path(path)
    if not p.is_file():
        raise DataError(f"{p}: mesh file not found")
    try:
        mesh = trimesh.load(p, force="mesh")
    except Exception as exc:  # trimesh raises many types for broken files
        raise DataError(f"{p}: unreadable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(f"{p}: mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise DataError(f"{p}: mesh has non-finite vertices")
    return mesh


def unit_scale(mesh: trimesh.Trimesh, units: str) -> float:
    """Returns the factor to metres for `units`; 'auto' chooses the unit giving the most plausible size."""
    if units != "auto":
        if units not in UNITS:
            raise DataError(f"--units: expected one of {[*UNITS, 'auto']}, got {units!r}")
        return UNITS[units]
    extent = float(max(mesh.extents))
    fits = [s for s in UNITS.values() if PLAUSIBLE_EXTENT[0] <= extent * s <= PLAUSIBLE_EXTENT[1]]
    candidates = fits or list(UNITS.values())
    return min(candidates, key=lambda s: abs(math.log(extent * s)))


def _up_rotation(up: str) -> np.ndarray:
    """Returns the 4x4 rotation taking the file's up axis to +z (y-up: +90 deg about x)."""
    if up == "z":
        return np.eye(4)
    if up == "y":
        return trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])
    raise DataError(f"--up: expected y, z or auto, got {up!r}")


def centre_on_floor(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Returns a copy translated so the xy bbox centre is at the origin and the lowest point at z = 0."""
    out = mesh.copy()
    lo, hi = out.bounds
    out.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return out


# Typical seat / mattress surface heights (m), the prior of the auto up-axis test.
TYPICAL_SURFACE = {"chair": 0.45, "armchair": 0.42, "sofa": 0.42, "table": 0.72, "low_stool": 0.32,
                   "high_stool": 0.70, "bed": 0.55}  # fmt: skip


@dataclass(frozen=True)
class _Pose:
    """A candidate pose of the mesh (z-up, on the floor) with its collision parts and top surface."""

    mesh: trimesh.Trimesh
    parts: list[Part]
    hm: HeightMap
    mask: np.ndarray | None

    @classmethod
    def of(cls, mesh: trimesh.Trimesh, pitch: float) -> _Pose:
        parts = convex_parts(mesh, pitch)
        model, data = compile_collision_model(parts_xml(parts))
        lo, hi = mesh.bounds
        hm = height_map(model, data, lo, hi, max_cells=48)
        return cls(mesh, parts, hm, largest_plateau(hm))

    def up_score(self, category: str) -> float:
        """Returns footprint coverage seen from above minus 2 x the seat-height error vs the category prior.

        Upright furniture covers its footprint from above (seat, mattress); lying on its side or back it
        leaves most of it empty and its flat top sits at an implausible height.
        """
        if self.mask is None:
            return -np.inf
        cover = float(np.isfinite(self.hm.heights).mean())
        typical = TYPICAL_SURFACE.get(category)
        if typical is None:
            return cover
        z = seat_point(self.hm, self.mask)[2]
        return cover - 2.0 * abs(z - typical)

    def turned(self, yaw: float) -> _Pose:
        """Returns this pose turned by `yaw` (a multiple of 90 deg) about z; parts turn without re-voxelizing."""
        rot = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
        mesh = self.mesh.copy()
        mesh.apply_transform(rot)
        return _Pose(mesh, [rotate_part_z(p, yaw) for p in self.parts], self.hm, None)


def resolve_up(mesh: trimesh.Trimesh, up: str, category: str, pitch: float) -> _Pose:
    """Returns the z-up pose for `up` in {z, y, auto}; auto keeps the candidate with the best up score."""
    cands = ("z", "y") if up == "auto" else (up,)
    poses = []
    for cand in cands:
        m = mesh.copy()
        m.apply_transform(_up_rotation(cand))
        poses.append(_Pose.of(centre_on_floor(m), pitch))
    # max() keeps the first (z) on ties.
    return max(poses, key=lambda p: p.up_score(category))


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


def import_mesh(
    path: str | Path,
    category: str,
    units: str = "auto",
    up: str = "auto",
    facing: str = "auto",
    name: str | None = None,
    pitch: float = 0.02,
    density: float = 300.0,
) -> SceneObject:
    """Returns a SceneObject from the mesh file `path` (see the module docstring for each step)."""
    if category not in CATEGORIES:
        raise DataError(f"--category: expected one of {list(CATEGORIES)}, got {category!r}")
    if facing != "auto" and facing not in FACINGS:
        raise DataError(f"--facing: expected one of {[*FACINGS, 'auto']}, got {facing!r}")
    if up not in ("y", "z", "auto"):
        raise DataError(f"--up: expected y, z or auto, got {up!r}")
    mesh = load_mesh(path)
    scale = unit_scale(mesh, units)
    mesh.apply_scale(scale)
    pose = resolve_up(mesh, up, category, pitch)
    if facing != "auto":
        yaw = -FACINGS[facing]
    else:
        yaw = auto_facing(pose) if category in SIT_CATEGORIES or category in LIE_CATEGORIES else 0.0
    if abs(yaw) > 1e-9:
        pose = pose.turned(yaw)
    params = (("facing_yaw", round(yaw, 6)), ("pitch", pitch), ("unit_scale", scale), ("up", up))
    obj_name = name or Path(path).stem
    return assemble(category, obj_name, pose.parts, pose.mesh, density, params, source=str(path))

"""Approximate convex decomposition of a user mesh into MuJoCo collision parts.

MuJoCo collides every mesh geom as its convex hull, so a chair given as one mesh would be a solid lump.
The mesh is split into connected components; a component that nearly fills its own convex hull (filled
voxel volume / hull volume >= CONVEX_FILL) becomes one convex mesh piece, anything else (a whole chair in
one component, thin or open surfaces) is voxelized at `pitch`, filled, and the occupied voxels are merged
greedily into axis-aligned boxes. Box tops lie within one pitch of the true surface, which keeps seats
sit-able and the ray-cast seat height within ~pitch of the mesh.

Repair: an open component (a box missing a face, a cushion with flipped faces) gets its triangle and
quad holes filled and its winding fixed on a copy before the fill test, so it can still be one hull.
Flat and sheet-thin components (a seat or back that is a single zero-thickness quad) take the voxel
path, and their boxes are made MIN_THICKNESS thick (downward for horizontal sheets), so they keep a
solid collision part and the mass of a 5 mm plate instead of vanishing: MuJoCo rejects such meshes
('mesh volume is too small' or 'coplanar vertices'), and its `inertia="shell"` option would still
refuse exactly coplanar meshes and reads the density per area (kg/m^2), so it is not used.

Bounded work for meshes as users have them: more than MAX_COMPONENTS components (polygon soups, scanned
clutter) are voxelized together as one; hull pieces thinner than MIN_THICKNESS (2 x volume / area, so a
diagonal sliver counts as thin) go to the voxel path, as MuJoCo rejects near-zero mesh volumes; the pitch
is coarsened until the voxel grid has at most MAX_VOXELS cells; and an optional `Budget` is checked
between components and retries.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage

from physhsi.scene.meshcheck import Budget
from physhsi.scene.parts import Part, box_part

CONVEX_FILL = 0.8  # fraction of the hull a component must fill to be kept as one convex piece
MIN_THICKNESS = 0.005  # m, thinner hulls are degenerate for MuJoCo and go to the voxel path
MAX_COMPONENTS = 64  # more connected components than this are voxelized as one mesh
MAX_VOXELS = 3_000_000  # cells of one voxel grid (about 1 s of voxelization)
REPAIR_MAX_FACES = 50_000  # open components up to this size get hole filling before the fill test


def greedy_boxes(occ: np.ndarray) -> list[tuple[int, int, int, int, int, int]]:
    """Returns boxes (i0, j0, k0, i1, j1, k1), inclusive voxel index ranges, that exactly tile `occ` [X, Y, Z].

    Each seed voxel grows along z first (legs and backs become single columns), then y, then x.
    """
    todo = occ.astype(bool).copy()
    nx, ny, nz = todo.shape
    boxes = []
    for i, j, k in np.argwhere(todo):
        if not todo[i, j, k]:
            continue
        k1 = k
        while k1 + 1 < nz and todo[i, j, k1 + 1]:
            k1 += 1
        j1 = j
        while j1 + 1 < ny and todo[i, j1 + 1, k : k1 + 1].all():
            j1 += 1
        i1 = i
        while i1 + 1 < nx and todo[i1 + 1, j : j1 + 1, k : k1 + 1].all():
            i1 += 1
        todo[i : i1 + 1, j : j1 + 1, k : k1 + 1] = False
        boxes.append((int(i), int(j), int(k), int(i1), int(j1), int(k1)))
    return boxes


Filled = tuple[
    np.ndarray, np.ndarray, float
]  # (occupancy [X, Y, Z] bool, voxel (0,0,0) centre [3] m, pitch m)


def surface_points(mesh: trimesh.Trimesh, step: float) -> np.ndarray:
    """Returns points [N, 3] covering every triangle of `mesh` with spacing at most `step` (a barycentric
    grid per triangle; vectorised per grid size, no subdivision, so polygon soups cost what their area does)."""
    tris = mesh.triangles
    edge = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=-1).max(axis=1)
    n = np.clip(np.ceil(edge / step), 1, 1000).astype(int)
    out = [mesh.vertices]
    for k in np.unique(n):
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = i + j <= k
        w = np.stack([i[keep], j[keep], k - i[keep] - j[keep]], axis=1) / k  # [P, 3] barycentric
        out.append((w @ tris[n == k]).reshape(-1, 3))
    return np.concatenate(out)


def _filled_grid(mesh: trimesh.Trimesh, pitch: float) -> Filled:
    """Returns the filled voxelization of `mesh`: surface voxels (points rounded to the nearest voxel
    centre, as trimesh does) with enclosed cavities filled; `pitch` coarsened by 1.25x steps until the
    grid has at most MAX_VOXELS cells."""
    while float(np.prod(mesh.extents / pitch + 1)) > MAX_VOXELS:
        pitch *= 1.25
    idx = np.round(surface_points(mesh, pitch / 2) / pitch).astype(np.int64)
    lo = idx.min(axis=0)
    idx -= lo
    occ = np.zeros(idx.max(axis=0) + 1, dtype=bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return ndimage.binary_fill_holes(occ), lo * pitch, pitch


def _thicken(
    lo: np.ndarray, hi: np.ndarray, thin: np.ndarray, floor: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Returns box corners (m) grown to MIN_THICKNESS along the `thin` [3] bool axes: a horizontal sheet
    grows downward from its top (seat and table heights stay), a vertical one about its middle; a box
    pushed below `floor` (z, m) is lifted onto it."""
    lo, hi = lo.copy(), hi.copy()
    for ax in np.flatnonzero(thin & (hi - lo < MIN_THICKNESS)):
        if ax == 2:
            lo[2] = hi[2] - MIN_THICKNESS
        else:
            mid = (lo[ax] + hi[ax]) / 2
            lo[ax], hi[ax] = mid - MIN_THICKNESS / 2, mid + MIN_THICKNESS / 2
    if floor is not None and lo[2] < floor:
        hi[2] += floor - lo[2]
        lo[2] = floor
    return lo, hi


def voxel_boxes(
    mesh: trimesh.Trimesh, pitch: float, filled: Filled | None = None, floor: float | None = None
) -> list[Part]:
    """Returns box parts (object frame, m) covering the filled voxelization of `mesh` at `pitch` m
    (`filled`: a grid from `_filled_grid` to reuse). Along axes where `mesh` is thinner than
    MIN_THICKNESS (a flat or sheet-metal panel) the boxes are MIN_THICKNESS thick (`_thicken`, never
    below `floor`), so zero-thickness panels keep a solid collision part and a plate's mass."""
    occ, origin, pitch = filled if filled is not None else _filled_grid(mesh, pitch)
    thin = mesh.extents < MIN_THICKNESS
    if thin.any():  # one layer across a sheet; its boxes span the sheet's whole thickness
        occ = np.asarray(occ.any(axis=tuple(int(a) for a in np.flatnonzero(thin)), keepdims=True))
    bounds = np.asarray(mesh.bounds, dtype=float)
    parts = []
    for i0, j0, k0, i1, j1, k1 in greedy_boxes(occ):
        # Voxels overhang the surface by up to half a pitch: clip to the mesh bounds (floor stays at z = 0).
        lo = np.maximum(origin + (np.array([i0, j0, k0]) - 0.5) * pitch, bounds[0])
        hi = np.minimum(origin + (np.array([i1, j1, k1]) + 0.5) * pitch, bounds[1])
        lo[thin], hi[thin] = bounds[0][thin], bounds[1][thin]
        lo, hi = _thicken(lo, hi, thin, floor)
        if np.any(hi - lo < 1e-4):
            continue
        parts.append(box_part(tuple((lo + hi) / 2), tuple((hi - lo) / 2), "voxel"))
    return parts


def _pieces(comp: trimesh.Trimesh, pitch: float, floor: float | None = None) -> list[Part]:
    """Returns [the component's convex hull] if the component nearly fills it, else its voxel boxes
    (one voxelization serves both the fill test and the boxes of an open surface; `floor`: z, m)."""
    filled = None
    try:
        with np.errstate(invalid="ignore", divide="ignore"):  # flat input: zero-volume mass properties
            hull: trimesh.Trimesh | None = comp.convex_hull
    except Exception:  # qhull fails on flat or degenerate input: use the voxel path
        hull = None
    if hull is not None and _thick(hull):
        volume = solid_volume(comp)
        if volume is not None:
            fill = volume / hull.volume
        else:
            filled = _filled_grid(comp, pitch)
            fill = float(filled[0].sum()) * filled[2] ** 3 / hull.volume
        if fill >= CONVEX_FILL:
            verts = np.asarray(hull.vertices, dtype=float)
            return [Part("mesh", (), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), verts, "hull")]
    return voxel_boxes(comp, pitch, filled, floor)


def solid_volume(comp: trimesh.Trimesh) -> float | None:
    """Returns the volume (m^3) `comp` encloses, or None when it encloses none. An open component (at
    most REPAIR_MAX_FACES faces) is repaired on a copy first: triangle and quad holes filled
    (`fill_holes`), then the winding made consistent (`fix_winding`), so a box missing a face or with
    flipped faces still counts as solid."""
    mesh = comp
    if not mesh.is_watertight:
        if len(mesh.faces) > REPAIR_MAX_FACES:
            return None
        mesh = comp.copy()
        mesh.fill_holes()
        if not mesh.is_watertight:
            return None
    if not mesh.is_winding_consistent:
        mesh = mesh.copy()
        trimesh.repair.fix_winding(mesh)
    volume = abs(float(mesh.volume))
    return volume if volume > 0 else None


def _thick(hull: trimesh.Trimesh) -> bool:
    """Returns True when a hull is thick enough for MuJoCo: every bbox extent and 2 x volume / area (the
    thickness of a slab, so a tilted sliver counts as thin) at least MIN_THICKNESS."""
    return bool(
        min(hull.extents) >= MIN_THICKNESS
        and hull.volume > 0
        and 2 * hull.volume / hull.area >= MIN_THICKNESS
    )


def convex_parts(
    mesh: trimesh.Trimesh, pitch: float = 0.02, max_parts: int = 256, budget: Budget | None = None
) -> list[Part]:
    """Returns collision parts (convex hull pieces and voxel boxes) approximating `mesh` (object frame, m).

    When the result has more than `max_parts` parts the voxel pitch is coarsened by 1.5x and retried;
    `budget` (if given) is checked between components and attempts.
    """
    # body_count is cheap; split() builds one Trimesh per component (minutes for a polygon soup).
    floor = float(mesh.bounds[0][2])
    many = mesh.body_count > MAX_COMPONENTS
    comps = [mesh] if many else [c for c in mesh.split(only_watertight=False) if len(c.faces)]
    parts: list[Part] = []
    for _ in range(4):
        parts = []
        for comp in comps:
            if budget is not None:
                budget.check("collision decomposition")
            parts.extend(_pieces(comp, pitch, floor))
        if len(parts) <= max_parts:
            return parts
        pitch *= 1.5
    return parts

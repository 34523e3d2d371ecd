"""Approximate convex decomposition of a user mesh into MuJoCo collision parts.

MuJoCo collides every mesh geom as its convex hull, so a chair given as one mesh would be a solid lump.
The mesh is split into connected components; a component that nearly fills its own convex hull (filled
voxel volume / hull volume >= CONVEX_FILL) becomes one convex mesh piece, anything else (a whole chair in
one component, thin or open surfaces) is voxelized at `pitch`, filled, and the occupied voxels are merged
greedily into axis-aligned boxes. Box tops lie within one pitch of the true surface, which keeps seats
sit-able and the ray-cast seat height within ~pitch of the mesh.
"""

from __future__ import annotations

import numpy as np
import trimesh

from physhsi.scene.parts import Part, box_part

CONVEX_FILL = 0.8  # fraction of the hull a component must fill to be kept as one convex piece
MIN_THICKNESS = 0.005  # m, thinner hulls are degenerate for MuJoCo and go to the voxel path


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


def voxel_boxes(mesh: trimesh.Trimesh, pitch: float) -> list[Part]:
    """Returns box parts (object frame, m) covering the filled voxelization of `mesh` at `pitch` m."""
    grid = mesh.voxelized(pitch).fill()
    origin = grid.transform[:3, 3]  # voxel (0, 0, 0) centre; trimesh grids are axis aligned
    parts = []
    for i0, j0, k0, i1, j1, k1 in greedy_boxes(grid.matrix):
        # Voxels overhang the surface by up to half a pitch: clip to the mesh bounds (floor stays at z = 0).
        lo = np.maximum(origin + (np.array([i0, j0, k0]) - 0.5) * pitch, mesh.bounds[0])
        hi = np.minimum(origin + (np.array([i1, j1, k1]) + 0.5) * pitch, mesh.bounds[1])
        if np.any(hi - lo < 1e-4):
            continue
        parts.append(box_part(tuple((lo + hi) / 2), tuple((hi - lo) / 2), "voxel"))
    return parts


def _convex_piece(comp: trimesh.Trimesh, pitch: float) -> Part | None:
    """Returns the component's convex hull as a mesh part if the component nearly fills it, else None."""
    try:
        hull = comp.convex_hull
    except Exception:  # qhull fails on flat or degenerate input: use the voxel path
        return None
    if min(hull.extents) < MIN_THICKNESS or hull.volume <= 0:
        return None
    if comp.is_watertight and comp.volume > 0:
        fill = comp.volume / hull.volume
    else:
        fill = comp.voxelized(pitch).fill().filled_count * pitch**3 / hull.volume
    if fill < CONVEX_FILL:
        return None
    return Part(
        "mesh", (), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), np.asarray(hull.vertices, dtype=float), "hull"
    )


def convex_parts(mesh: trimesh.Trimesh, pitch: float = 0.02, max_parts: int = 256) -> list[Part]:
    """Returns collision parts (convex hull pieces and voxel boxes) approximating `mesh` (object frame, m).

    When the result has more than `max_parts` parts the voxel pitch is coarsened by 1.5x and retried.
    """
    for _ in range(4):
        parts: list[Part] = []
        for comp in mesh.split(only_watertight=False):
            if len(comp.faces) == 0:
                continue
            piece = _convex_piece(comp, pitch)
            parts.extend([piece] if piece is not None else voxel_boxes(comp, pitch))
        if len(parts) <= max_parts:
            return parts
        pitch *= 1.5
    return parts

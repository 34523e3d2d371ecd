"""Interaction targets computed from collision geometry by ray casting (never typed in per instance).

A top-down height map is ray cast with MuJoCo `mj_ray` onto the compiled collision geoms of an object
(exactly what the character touches). The seat / mattress is the largest flat plateau between 0.15 and
1.1 m; the sit point is its most interior cell (distance transform), as TokenHSI's height-map rule
(surface + 0.1 m) but robust to L-shaped sofas. Lie targets run along the bed's headboard direction or the
sofa's backrest (else the plateau's long axis), the head at the higher end, on a pillow if there is one. Box grasp points come from
horizontal rays onto the +-y side faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy import ndimage

from physhsi.scene.objects import HEAD_ABOVE_SURFACE, HIP_ABOVE_SURFACE, Targets, Vec3

SEAT_MIN_Z = 0.15  # m, lowest surface that counts as a seat or mattress
SEAT_MAX_Z = 1.10  # m, highest (high stools, tables)
FLAT_TOL = 0.03  # m, max height spread in a 3x3 neighbourhood of a flat cell
HEAD_TO_HIP = 0.46  # m, AMP humanoid pelvis -> head body distance (0.236 + 0.224)
MIN_LIE_LENGTH = 1.0  # m, a plateau shorter than this cannot be lain on


@dataclass(frozen=True)
class HeightMap:
    """Top surface of an object: heights [NY, NX] m (nan = no geometry) over cell centres xs [NX], ys [NY]."""

    xs: np.ndarray
    ys: np.ndarray
    heights: np.ndarray

    @property
    def cell(self) -> float:
        """Returns the cell edge length in metres."""
        return float(self.xs[1] - self.xs[0]) if len(self.xs) > 1 else 0.0

    def height_at(self, x: float, y: float, radius: float = 0.05) -> float:
        """Returns the highest surface z (m) within `radius` of (x, y); nan when nothing is there."""
        gx, gy = np.meshgrid(self.xs, self.ys)
        near = (gx - x) ** 2 + (gy - y) ** 2 <= radius**2
        vals = self.heights[near]
        vals = vals[np.isfinite(vals)]
        return float(vals.max()) if len(vals) else float("nan")


def compile_collision_model(xml: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Returns a compiled model and forwarded data for an MJCF string (geoms placed, ready for rays)."""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def cast_down(
    model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray, top: float
) -> tuple[np.ndarray, np.ndarray]:
    """Casts rays straight down from `points` [N, 2] (xy, m) at height `top`.

    Returns (hit z [N] in m, nan where nothing is hit; geom id [N], -1 where nothing is hit).
    """
    down = np.array([0.0, 0.0, -1.0])
    gid = np.zeros(1, dtype=np.int32)
    z = np.full(len(points), np.nan)
    ids = np.full(len(points), -1, dtype=np.int32)
    origin = np.zeros(3)
    origin[2] = top
    for i, (x, y) in enumerate(points):
        origin[0], origin[1] = x, y
        d = mujoco.mj_ray(model, data, origin, down, None, 1, -1, gid)
        if d >= 0:
            z[i] = top - d
            ids[i] = gid[0]
    return z, ids


def height_map(
    model: mujoco.MjModel, data: mujoco.MjData, lo: np.ndarray, hi: np.ndarray, max_cells: int = 64
) -> HeightMap:
    """Returns the top-down height map of `model` over the xy box [lo, hi] (m, object frame)."""
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    cell = float(np.clip(extent / max_cells, 0.01, 0.05))
    xs = np.arange(lo[0] + cell / 2, hi[0], cell)
    ys = np.arange(lo[1] + cell / 2, hi[1], cell)
    gx, gy = np.meshgrid(xs, ys)
    z, _ = cast_down(model, data, np.stack([gx.ravel(), gy.ravel()], axis=1), float(hi[2]) + 0.5)
    return HeightMap(xs, ys, z.reshape(gx.shape))


def _flat_mask(h: np.ndarray) -> np.ndarray:
    """Returns cells [NY, NX] in the seat height band whose 3x3 neighbourhood spread is under FLAT_TOL."""
    filled = np.where(np.isfinite(h), h, -10.0)
    spread = ndimage.maximum_filter(filled, size=3) - ndimage.minimum_filter(filled, size=3)
    return np.isfinite(h) & (h >= SEAT_MIN_Z) & (h <= SEAT_MAX_Z) & (spread < FLAT_TOL)


def largest_plateau(hm: HeightMap) -> np.ndarray | None:
    """Returns the boolean mask [NY, NX] of the largest flat surface in the seat band, or None."""
    labels, n = ndimage.label(_flat_mask(hm.heights))
    if n == 0:
        return None
    areas = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n + 1))
    best = int(np.argmax(areas)) + 1
    mask = labels == best
    return mask if mask.sum() >= 4 else None


def seat_point(hm: HeightMap, mask: np.ndarray) -> tuple[float, float, float]:
    """Returns (x, y, surface z) of the most interior plateau cell (nearest the centroid among ties)."""
    dist = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
    iy, ix = np.nonzero(dist >= 0.8 * dist.max())
    cy, cx = np.nonzero(mask)
    k = int(np.argmin((ix - cx.mean()) ** 2 + (iy - cy.mean()) ** 2))
    x, y = float(hm.xs[ix[k]]), float(hm.ys[iy[k]])
    gx, gy = np.meshgrid(hm.xs, hm.ys)
    near = mask & ((gx - x) ** 2 + (gy - y) ** 2 <= 0.1**2)
    return x, y, float(np.median(hm.heights[near]))


def sit_target(hm: HeightMap) -> tuple[Vec3, float] | None:
    """Returns (sit pelvis target [3] m, seat surface height m) from the height map, or None."""
    mask = largest_plateau(hm)
    if mask is None:
        return None
    x, y, z = seat_point(hm, mask)
    return (x, y, z + HIP_ABOVE_SURFACE), z


def _end_height(hm: HeightMap, mask: np.ndarray, centre: np.ndarray, axis: np.ndarray, sign: float) -> float:
    """Returns the highest geometry within 0.35 m beyond the plateau end on the `sign` side of `axis`."""
    gx, gy = np.meshgrid(hm.xs, hm.ys)
    rel = np.stack([gx - centre[0], gy - centre[1]], axis=-1)
    along = rel @ axis * sign
    across = np.abs(rel @ np.array([-axis[1], axis[0]]))
    end = float(along[mask].max())
    width = float(across[mask].max())
    zone = (along > end - 0.15) & (along < end + 0.35) & (across <= width) & np.isfinite(hm.heights)
    return float(hm.heights[zone].max()) if zone.any() else -np.inf


def _snap(v: np.ndarray) -> np.ndarray:
    """Returns the signed coordinate axis [2] nearest the xy direction `v` (objects are axis aligned)."""
    out = np.zeros(2)
    k = int(np.argmax(np.abs(v)))
    out[k] = 1.0 if v[k] >= 0 else -1.0
    return out


def lie_axis(hm: HeightMap, mask: np.ndarray, category: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Returns (plateau centre [2], unit body axis [2], head sign +-1) for lying on the plateau `mask`.

    Beds: along the headboard direction, head toward it. Sofas: along the backrest, head toward the
    higher end (armrest, pillow). Without a detected back: the plateau's long axis, head to the higher end.
    """
    iy, ix = np.nonzero(mask)
    pts = np.stack([hm.xs[ix], hm.ys[iy]], axis=1)
    x, y, z = seat_point(hm, mask)  # interior even for L-shaped plateaus, unlike the mean
    centre = np.array([x, y])
    back = back_direction(hm, (x, y), z)
    if back is not None and category == "bed":
        return centre, _snap(back), 1.0
    if back is not None and category == "sofa":
        b = _snap(back)
        axis = np.array([abs(b[1]), abs(b[0])])
    else:
        axis = _snap(np.linalg.svd(pts - centre, full_matrices=False)[2][0])
        axis = np.abs(axis)
    hi_pos = _end_height(hm, mask, centre, axis, 1.0)
    hi_neg = _end_height(hm, mask, centre, axis, -1.0)
    return centre, axis, 1.0 if hi_pos >= hi_neg - 1e-3 else -1.0


def _xy(p: np.ndarray) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _on_pillow(hm: HeightMap, end_xy: np.ndarray, outward: np.ndarray, surface: float) -> bool:
    """Returns True when a pillow (0.02-0.35 m above the mattress, >= 0.25 m long) lies beyond `end_xy`."""
    for d in (0.12, 0.25):
        z = hm.height_at(*_xy(end_xy + outward * d), radius=0.03)
        if not (surface + 0.02 < z <= surface + 0.35):
            return False
    return True


def lie_targets(hm: HeightMap, category: str = "bed") -> tuple[Vec3, Vec3] | None:
    """Returns (hip target [3], head target [3]) lying on the largest plateau, or None if it is too short.

    The head goes on a pillow beyond the plateau end when there is one, else 0.2 m inside the end.
    """
    mask = largest_plateau(hm)
    if mask is None:
        return None
    centre, axis, sign = lie_axis(hm, mask, category)
    iy, ix = np.nonzero(mask)
    rel = np.stack([hm.xs[ix], hm.ys[iy]], axis=1) - centre
    strip = np.abs(rel @ np.array([-axis[1], axis[0]])) <= 0.15  # cells along the body line
    proj = rel[strip] @ axis
    if len(proj) == 0 or proj.max() - proj.min() < MIN_LIE_LENGTH:
        return None
    outward = axis * sign
    end_xy = centre + outward * (proj.max() if sign > 0 else -proj.min())
    surface = float(np.median(hm.heights[mask]))
    head_xy = end_xy + outward * 0.15 if _on_pillow(hm, end_xy, outward, surface) else end_xy - outward * 0.2
    hip_xy = head_xy - outward * HEAD_TO_HIP
    head_z = hm.height_at(*_xy(head_xy), radius=0.06) + HEAD_ABOVE_SURFACE
    hip_z = hm.height_at(*_xy(hip_xy), radius=0.06) + HIP_ABOVE_SURFACE
    if not (np.isfinite(head_z) and np.isfinite(hip_z)):
        return None
    return (float(hip_xy[0]), float(hip_xy[1]), hip_z), (float(head_xy[0]), float(head_xy[1]), head_z)


def grasp_targets(
    model: mujoco.MjModel, data: mujoco.MjData, centre: np.ndarray, reach: float
) -> tuple[tuple[Vec3, Vec3], tuple[Vec3, Vec3]] | None:
    """Returns ((left, right) side-centre points [2][3], outward normals [2][3]) by rays toward `centre`."""
    points, normals = [], []
    gid = np.zeros(1, dtype=np.int32)
    for side in (1.0, -1.0):
        origin = centre + np.array([0.0, side * reach, 0.0])
        normal = np.zeros(3)
        d = mujoco.mj_ray(model, data, origin, np.array([0.0, -side, 0.0]), None, 1, -1, gid, normal)
        if d < 0:
            return None
        hit = origin + d * np.array([0.0, -side, 0.0])
        points.append((float(hit[0]), float(hit[1]), float(hit[2])))
        normals.append((float(normal[0]), float(normal[1]), float(normal[2])))
    return (points[0], points[1]), (normals[0], normals[1])


def back_direction(hm: HeightMap, sit_xy: tuple[float, float], seat_z: float) -> np.ndarray | None:
    """Returns the unit xy direction [2] from the seat toward the backrest/headboard, or None.

    Tall cells (more than 0.15 m above the seat) are averaged relative to the seat point; symmetric
    armrests cancel, so what remains points at the back. None when nothing tall or no clear side.
    """
    gx, gy = np.meshgrid(hm.xs, hm.ys)
    tall = np.isfinite(hm.heights) & (hm.heights > seat_z + 0.15)
    if tall.sum() < 3:
        return None
    d = np.array([gx[tall].mean() - sit_xy[0], gy[tall].mean() - sit_xy[1]])
    n = float(np.linalg.norm(d))
    return d / n if n > 0.05 else None


def compute_targets(
    xml: str, category: str, lo: np.ndarray, hi: np.ndarray, sit: bool, lie: bool
) -> tuple[Targets, HeightMap]:
    """Returns (targets, height map) of the object in `xml` (a standalone model without floor).

    lo / hi [3] are the object's bounding box corners (m); `sit` / `lie` choose which targets to compute;
    boxes also get grasp targets.
    """
    model, data = compile_collision_model(xml)
    hm = height_map(model, data, lo, hi)
    kw: dict[str, object] = {}
    if sit:
        found = sit_target(hm)
        if found is not None:
            kw["sit"], kw["seat_height"] = found
    if lie:
        found_lie = lie_targets(hm, category)
        if found_lie is not None:
            kw["lie_hip"], kw["lie_head"] = found_lie
    if category == "box":
        centre = (np.asarray(lo) + np.asarray(hi)) / 2.0
        reach = float(hi[1] - lo[1]) + 0.5
        found_grasp = grasp_targets(model, data, centre, reach)
        if found_grasp is not None:
            kw["grasp_points"], kw["grasp_normals"] = found_grasp
    return Targets(**kw), hm  # type: ignore[arg-type]

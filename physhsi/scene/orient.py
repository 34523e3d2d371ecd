"""Up axis and units of a furniture mesh from evidence: category size priors plus mesh cues.

Every candidate (up in +-x, +-y, +-z) x (unit in m, cm, mm, inch, or `arbitrary` = rescaled so the height
is the category's typical height) gets a penalty, a sum of log-ratios and fixed costs (0 = perfect):

* size: how far the height and the longest horizontal extent fall outside the category's range (`PRIORS`);
* support surface: the height of the largest surface seen from above (the highest surface sample in
  each of 32 x 32 footprint columns; the most common height above the bottom 10 %) against the
  category's seat / mattress / top range;
* ground contact: the surface centroid must project inside the convex hull of the lowest vertices (an
  upside-down chair stands on the edge of its backrest and would fall), else `UNSTABLE`;
* symmetry: furniture is mirror symmetric about a vertical plane; on its side that plane is horizontal.
  `SYMMETRY` x the fraction of surface samples without a mirror partner (best vertical plane);
* priors: `arbitrary` costs `ARBITRARY` (a real unit that fits wins), and up axes other than +z / +y cost
  a little so exact ties keep the common conventions.

The score printed is exp(-penalty). `--up` / `--units` restrict the candidates to the one given.

Cost: scoring sees the mesh through a `ScoringView` built in one vectorised pass over the faces: 6000
area-weighted surface samples, the exact bounding box and area centroid, and the vertices snapped to a
grid of 1/1000 of the largest extent (what the contact test resolves anyway), randomly sub-sampled to
at most MAX_VIEW_VERTICES beyond that. So the six candidate axes cost the same for a 400k-face polygon
soup as for a 10k-face mesh; the import keeps the full mesh for its geometry (collision and visual).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from physhsi.scene.meshcheck import Budget

UNIT_SCALES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254}
UNITS = (*UNIT_SCALES, "arbitrary")
UP_AXES = ("+z", "+y", "-z", "-y", "+x", "-x")
UP_ALIASES = {"z": "+z", "y": "+y", "x": "+x"}
ARBITRARY = 0.35  # penalty of rescaling to the typical height (about a 40 % size misfit)
UNSTABLE = 1.0  # penalty of a pose that would tip over
SYMMETRY = 0.4  # penalty weight of the unmatched-sample fraction
AXIS_PRIOR = {"+z": 0.0, "+y": 0.01, "-z": 0.03, "-y": 0.03, "+x": 0.03, "-x": 0.03}
IMPLAUSIBLE = 0.3  # best penalty above which the import warns (score < 0.74)
SAMPLES = 6000  # area-weighted surface samples scored per mesh
VIEW_GRID = 1e-3  # fraction of the largest extent: vertex snapping grid of the scoring view
MAX_VIEW_VERTICES = 200_000  # snapped vertices above this are sub-sampled at random


@dataclass(frozen=True)
class Prior:
    """Size prior of a category (m): height range, longest horizontal extent range, seat/top height range
    (None: no surface prior), and the typical height used by `arbitrary` units."""

    height: tuple[float, float]
    length: tuple[float, float]
    surface: tuple[float, float] | None
    typical_height: float


PRIORS: dict[str, Prior] = {
    "chair": Prior((0.75, 1.1), (0.35, 0.8), (0.38, 0.55), 0.90),
    "armchair": Prior((0.65, 1.1), (0.5, 1.1), (0.35, 0.55), 0.85),
    "sofa": Prior((0.6, 1.2), (1.2, 3.6), (0.35, 0.5), 0.85),
    "table": Prior((0.55, 0.85), (0.5, 2.5), (0.55, 0.85), 0.74),
    "low_stool": Prior((0.25, 0.5), (0.25, 0.6), (0.25, 0.5), 0.35),
    "high_stool": Prior((0.6, 0.95), (0.3, 0.6), (0.6, 0.9), 0.75),
    "bed": Prior((0.4, 1.4), (1.8, 2.3), (0.4, 0.7), 1.00),
    "box": Prior((0.1, 1.0), (0.15, 1.2), None, 0.40),
}


def up_rotation(up: str) -> np.ndarray:
    """Returns the 3x3 rotation taking the file axis `up` (+x ... -z) to +z (fixed, so --facing is stable)."""
    c, s = 0.0, 1.0  # cos / sin of 90 deg
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # +90 deg about x: +y -> +z
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # +90 deg about y: -x -> +z
    return {
        "+z": np.eye(3),
        "-z": np.diag([1.0, -1.0, -1.0]),
        "+y": rx,
        "-y": rx.T,
        "+x": ry.T,
        "-x": ry,
    }[up]


def _misfit(x: float, rng: tuple[float, float]) -> float:
    """Returns how far `x` lies outside [lo, hi] in log units (0 inside)."""
    if x <= 0:
        return 10.0
    return max(0.0, math.log(rng[0] / x), math.log(x / rng[1]))


@dataclass(frozen=True)
class _AxisEvidence:
    """Scale-free evidence for one up axis: height and longest horizontal extent (file units), support
    surface height / height, stable on the floor, unmatched mirror fraction."""

    height: float
    length: float
    surface_frac: float | None
    stable: bool
    asymmetry: float


def _top_surface(samples: np.ndarray, height: float, cells: int = 32) -> float | None:
    """Returns the height fraction of the largest surface seen from above, or None.

    `samples` [N, 3] are surface points with up = +z and the floor at z = 0. The footprint is split into
    `cells` x `cells` columns; each column's highest sample is what a top-down view sees (undersides and
    normals do not matter, so open or badly wound meshes work). The most common of those heights above
    the bottom 10 % (bins of 1/30 of the height) is the seat, mattress or top.
    """
    if height <= 0:
        return None
    xy = samples[:, :2]
    lo, span = xy.min(axis=0), np.maximum(np.ptp(xy, axis=0), 1e-12)
    ij = np.minimum((((xy - lo) / span) * cells).astype(int), cells - 1)
    top = np.full(cells * cells, -np.inf)
    np.maximum.at(top, ij[:, 0] * cells + ij[:, 1], samples[:, 2] / height)
    top = top[np.isfinite(top) & (top > 0.1)]
    if len(top) == 0:
        return None
    hist, edges = np.histogram(top, bins=30, range=(0.0, 1.0 + 1e-9))
    k = int(np.argmax(hist))
    return float(np.median(top[(top >= edges[k]) & (top <= edges[k + 1])]))


def _stable(verts: np.ndarray, centroid: np.ndarray, height: float) -> bool:
    """Returns True when `centroid` projects inside the hull of the vertices within 2 % of the floor."""
    low = verts[verts[:, 2] <= verts[:, 2].min() + 0.02 * height][:, :2]
    span = float(np.ptp(verts[:, :2], axis=0).max())
    if len(low) < 3 or span <= 0:
        return False
    # Contacts snapped to a 0.5 % grid: polygon soups repeat each corner many times.
    pts = np.unique(np.round(low / span, 3), axis=0)
    if len(pts) < 3:
        return False
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):  # collinear contacts: an edge, never stable
        return False
    inside = hull.equations[:, :2] @ (centroid[:2] / span) + hull.equations[:, 2]
    return bool(np.all(inside <= 1e-9))


def _asymmetry(samples: np.ndarray) -> float:
    """Returns the smallest fraction of `samples` [N, 3] (up = z) with no mirror partner within 3 % of the
    size, over vertical mirror planes through the centre along x, y and the two diagonals."""
    centre = (samples.min(axis=0) + samples.max(axis=0)) / 2
    p = samples - centre
    tol = 0.03 * float(np.ptp(samples, axis=0).max())
    tree = cKDTree(p)
    best = 1.0
    for ang in (0.0, math.pi / 2, math.pi / 4, -math.pi / 4):
        n = np.array([math.cos(ang), math.sin(ang), 0.0])
        mirrored = p - 2.0 * (p @ n)[:, None] * n
        d, _ = tree.query(mirrored, k=1)
        best = min(best, float(np.mean(d > tol)))
    return best


@dataclass(frozen=True)
class ScoringView:
    """What orientation scoring needs of a mesh (file frame and units): `samples` [SAMPLES, 3]
    area-weighted surface points, `vertices` [<= MAX_VIEW_VERTICES, 3] snapped to the VIEW_GRID grid,
    the exact bounding box `lo` / `hi` [3] and the area-weighted surface `centroid` [3]."""

    samples: np.ndarray
    vertices: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    centroid: np.ndarray

    @classmethod
    def of(cls, mesh: trimesh.Trimesh) -> ScoringView:
        """Returns the view of `mesh` (one pass over its faces; nothing is modified)."""
        verts = np.asarray(mesh.vertices, dtype=float)
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        step = VIEW_GRID * max(float((hi - lo).max()), 1e-300)
        cells = np.round((verts - lo) / step).astype(np.int64)
        key = (cells[:, 0] * (cells[:, 1].max() + 1) + cells[:, 1]) * (cells[:, 2].max() + 1) + cells[:, 2]
        _, first = np.unique(key, return_index=True)
        snapped = lo + cells[first] * step
        if len(snapped) > MAX_VIEW_VERTICES:
            keep = np.random.default_rng(0).choice(len(snapped), MAX_VIEW_VERTICES, replace=False)
            snapped = snapped[keep]
        area = np.asarray(mesh.area_faces)
        centroid = (mesh.triangles_center * area[:, None]).sum(axis=0) / max(float(area.sum()), 1e-300)
        samples, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=0)
        return cls(np.asarray(samples, dtype=float), snapped, lo, hi, centroid)


def _evidence(view: ScoringView, up: str) -> _AxisEvidence:
    """Returns the evidence for `up` (the view is rotated so `up` becomes +z; nothing is modified)."""
    rot = up_rotation(up)
    corners = np.stack([view.lo, view.hi]) @ rot.T  # axis permutation / flips: the bbox stays a bbox
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    height = float(hi[2] - lo[2])
    up_samples = view.samples @ rot.T
    return _AxisEvidence(
        height=height,
        length=float(max(hi[0] - lo[0], hi[1] - lo[1])),
        surface_frac=_top_surface(up_samples - [0.0, 0.0, lo[2]], height),
        stable=_stable(view.vertices @ rot.T, view.centroid @ rot.T, height),
        asymmetry=_asymmetry(up_samples[::4]),
    )


@dataclass(frozen=True)
class Orientation:
    """The chosen up axis and unit: `scale` converts file units to metres; `penalty` (0 = perfect) and the
    one-line `why`; `warning` is set when even the best candidate is implausible for the category."""

    up: str
    unit: str
    scale: float
    penalty: float
    why: str
    warning: str | None = None

    @property
    def score(self) -> float:
        """Returns exp(-penalty), 1 for a perfect fit."""
        return math.exp(-self.penalty)


def _candidate(ev: _AxisEvidence, up: str, unit: str, prior: Prior) -> tuple[float, float, list[str]]:
    """Returns (penalty, scale, reasons) of one (up, unit) candidate."""
    scale = prior.typical_height / ev.height if unit == "arbitrary" else UNIT_SCALES[unit]
    h, length = ev.height * scale, ev.length * scale
    pen = _misfit(h, prior.height) + _misfit(length, prior.length) + AXIS_PRIOR[up]
    notes = [f"{h:.2f} m tall", f"{length:.2f} m long"]
    if prior.surface is not None:
        if ev.surface_frac is None:
            pen += 0.5
        else:
            pen += _misfit(ev.surface_frac * h, prior.surface)
            notes.append(f"surface at {ev.surface_frac * h:.2f} m")
    if not ev.stable:
        pen += UNSTABLE
        notes.append("would tip over")
    pen += SYMMETRY * ev.asymmetry + (ARBITRARY if unit == "arbitrary" else 0.0)
    return pen, scale, notes


def infer_orientation(
    mesh: trimesh.Trimesh,
    category: str,
    up: str = "auto",
    units: str = "auto",
    budget: Budget | None = None,
) -> Orientation:
    """Returns the most plausible (up, unit) for a `category` mesh in file units; `up` / `units` other
    than 'auto' restrict the search to that value; `budget` (if given) is checked before each up axis."""
    prior = PRIORS[category]
    ups = UP_AXES if up == "auto" else (UP_ALIASES.get(up, up),)
    unit_list = UNITS if units == "auto" else (units,)
    view = ScoringView.of(mesh)
    best: tuple[float, str, str, float, list[str]] | None = None
    for u in ups:
        if budget is not None:
            budget.check("orientation")
        ev = _evidence(view, u)
        for unit in unit_list:
            pen, scale, notes = _candidate(ev, u, unit, prior)
            if best is None or pen < best[0] - 1e-9:
                best = (pen, u, unit, scale, notes)
    assert best is not None
    pen, u, unit, scale, notes = best
    unit_txt = f"units=arbitrary -> scaled x{scale:.3g}" if unit == "arbitrary" else f"units={unit}"
    why = (
        f"up={u} (score {math.exp(-pen):.2f}), {unit_txt} to a {notes[0]} {category} ({', '.join(notes[1:])})"
    )
    warning = None
    # Rescaling is a choice, not a misfit: only the shape evidence decides whether to warn.
    if pen - (ARBITRARY if unit == "arbitrary" else 0.0) > IMPLAUSIBLE:
        lo, hi = prior.height
        warning = (
            f"implausible size or pose for a {category}: best guess {', '.join(notes)} (a {category} is "
            f"{lo:.2f}-{hi:.2f} m tall); check the mesh or pass --units / --up"
        )
    return Orientation(u, unit, scale, pen, why, warning)

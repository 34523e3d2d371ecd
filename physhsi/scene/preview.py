"""Contact-sheet previews of scene objects (matplotlib, headless Agg), with the targets marked.

Markers: sit target red, lie hip blue, lie head green, box grasp points orange (object frame, metres).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from physhsi.scene.objects import SceneObject

MAX_FACES = 4000  # per object; denser visuals are subsampled so a sheet renders in seconds


def _target_markers(obj: SceneObject) -> list[tuple[np.ndarray, str, str]]:
    """Returns (points [K, 3], colour, label) for every target the object has."""
    t = obj.targets
    out = []
    for pt, colour, label in (
        (t.sit, "red", "sit"),
        (t.lie_hip, "blue", "lie hip"),
        (t.lie_head, "green", "head"),
    ):
        if pt is not None:
            out.append((np.asarray([pt]), colour, label))
    if t.grasp_points is not None:
        out.append((np.asarray(t.grasp_points), "orange", "grasp"))
    return out


def _draw(ax: object, obj: SceneObject) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    mesh = obj.visual
    faces = mesh.faces
    if len(faces) > MAX_FACES:
        faces = faces[np.linspace(0, len(faces) - 1, MAX_FACES).astype(int)]
    tris = mesh.vertices[faces]
    poly = Poly3DCollection(
        tris, facecolor=(0.7, 0.6, 0.5, 0.55), edgecolor=(0.3, 0.25, 0.2, 0.15), linewidths=0.2
    )
    ax.add_collection3d(poly)  # type: ignore[attr-defined]
    for pts, colour, label in _target_markers(obj):
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colour, s=60, depthshade=False, label=label, zorder=10)  # type: ignore[attr-defined]
    lo, hi = np.asarray(obj.bbox_min), np.asarray(obj.bbox_max)
    centre, half = (lo + hi) / 2, float(max(hi - lo)) / 2 + 0.05
    ax.set_xlim(centre[0] - half, centre[0] + half)  # type: ignore[attr-defined]
    ax.set_ylim(centre[1] - half, centre[1] + half)  # type: ignore[attr-defined]
    ax.set_zlim(0, 2 * half)  # type: ignore[attr-defined]
    ax.view_init(elev=25, azim=30)  # type: ignore[attr-defined]  # camera in front (+x): the sitter faces it
    seat = obj.targets.seat_height
    title = obj.name + (f"\nseat {seat:.2f} m" if seat is not None else "")
    ax.set_title(title, fontsize=7)  # type: ignore[attr-defined]
    ax.set_axis_off()  # type: ignore[attr-defined]


def contact_sheet(objects: Sequence[SceneObject], out: str | Path, columns: int = 4) -> Path:
    """Renders `objects` into a grid PNG at `out` (created) and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not objects:
        raise ValueError("no objects to preview")
    cols = min(columns, len(objects))
    rows = math.ceil(len(objects) / cols)
    fig = plt.figure(figsize=(3 * cols, 3 * rows), dpi=90)
    for i, obj in enumerate(objects):
        _draw(fig.add_subplot(rows, cols, i + 1, projection="3d"), obj)
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path

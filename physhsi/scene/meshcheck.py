"""Loading and validating user meshes up front, and the import time budget.

Every failure is one `DataError` line naming the file and the problem, raised before any expensive step:
no faces, non-finite vertices, zero-area faces only, a flat (planar) mesh, or a size no unit can explain
(largest extent outside MIN_EXTENT..MAX_EXTENT file units). Loading merges duplicate vertices so that
polygon soups (every triangle with its own corners) become connected surfaces.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import trimesh

from physhsi.errors import DataError

MIN_EXTENT = 1e-4  # file units: below this no unit (mm included) makes furniture, and floats lose precision
MAX_EXTENT = 1e6  # file units: 1 km in mm
FLAT_RATIO = 1e-3  # thinnest / largest principal extent below which the mesh is a plane
IMPORT_BUDGET_S = 30.0  # s, CPU time (time.process_time) allowed for one import


def read_mesh(path: Path, what: str = "mesh") -> trimesh.Trimesh:
    """Returns the file's geometry merged into one unprocessed mesh (file units); raises DataError naming
    the file when it is missing, unreadable or has no faces (`what` names the file's role)."""
    if not path.is_file():
        raise DataError(f"{path}: {what} file not found")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise DataError(f"{path}: unreadable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(f"{path}: mesh has no faces")
    return mesh


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """Returns the mesh in `path` (all geometry merged, duplicate vertices merged, file units) after
    `validate_mesh`; raises DataError naming the file for missing, unreadable or unusable meshes."""
    p = Path(path)
    mesh = read_mesh(p)
    validate_mesh(mesh, p)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def validate_mesh(mesh: trimesh.Trimesh, path: str | Path) -> None:
    """Raises DataError('<path>: <problem>') unless `mesh` has finite vertices, faces with area, a 3-D
    shape and a size some unit can explain; returns None."""
    verts = np.asarray(mesh.vertices, dtype=float)
    if len(mesh.faces) == 0:
        raise DataError(f"{path}: mesh has no faces")
    if not np.isfinite(verts).all():
        bad = int((~np.isfinite(verts)).any(axis=1).sum())
        raise DataError(f"{path}: mesh has {bad} non-finite (NaN/inf) vertices")
    used = verts[np.unique(mesh.faces)]
    extent = float(np.ptp(used, axis=0).max())
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        raise DataError(
            f"{path}: implausible mesh size: largest extent {extent:.3g} file units (expected furniture "
            f"in m, cm, mm or inches: {MIN_EXTENT:g}..{MAX_EXTENT:g} units)"
        )
    if float(mesh.area_faces.sum()) <= (extent * 1e-6) ** 2:
        raise DataError(f"{path}: every face has zero area")
    centred = used - used.mean(axis=0)
    # Singular values from the 3x3 scatter matrix: one pass, whatever the vertex count.
    sv = np.sqrt(np.maximum(np.linalg.eigvalsh(centred.T @ centred), 0.0))[::-1]
    if sv[2] < FLAT_RATIO * sv[0]:
        raise DataError(
            f"{path}: mesh is flat ({len(mesh.faces)} faces in one plane); furniture needs 3-D geometry"
        )


# What to do when the budget runs out during each stage (`Budget.check`'s default hint).
STAGE_HINTS = {
    "loading": "the file is too large to read in time: decimate it (fewer faces) before importing",
    "orientation": "pass --up and --units to skip the search, or decimate the mesh",
    "collision decomposition": "try a coarser --pitch or a simpler mesh",
    "facing": "try a coarser --pitch (fewer collision parts to ray-cast)",
    "targets": "try a coarser --pitch (fewer collision parts to ray-cast)",
}


class Budget:
    """A CPU-time deadline for one import; `check` raises DataError naming the file and the stage.

    Counts this process's CPU seconds (`time.process_time`, all threads), not wall time, so a machine
    busy with other work does not fail a cheap import (the wall time then runs longer than `seconds`).
    """

    def __init__(self, path: str | Path, seconds: float = IMPORT_BUDGET_S) -> None:
        self.path = path
        self.seconds = seconds
        self.start = time.process_time()

    def left(self) -> float:
        """Returns the CPU seconds left (negative once past the deadline)."""
        return self.seconds - (time.process_time() - self.start)

    def check(self, stage: str, hint: str | None = None) -> None:
        """Returns None while time is left; else raises DataError naming the file, the `stage` and `hint`
        (default: the stage's entry in STAGE_HINTS)."""
        if self.left() < 0:
            advice = hint or STAGE_HINTS.get(stage, "try a coarser --pitch or a simpler mesh")
            raise DataError(
                f"{self.path}: import exceeded its {self.seconds:.0f} s CPU budget during {stage}; {advice}"
            )

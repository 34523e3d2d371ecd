"""The object format: a directory with `object.json` (everything but the visual) and `visual.obj`.

object.json (units: metres, kilograms; frame: z up, floor origin, facing +x):
  format "physhsi-object", version 1, name, category, units "m", source, density, mass, com [3],
  inertia [6] (ixx iyy izz ixy ixz iyz about com), bbox_min [3], bbox_max [3], params {..},
  parts [{kind, size | vertices, pos [3], quat [4] wxyz, role}], targets {sit, seat_height, lie_hip,
  lie_head, grasp_points, grasp_normals} (null when absent).
Loading validates every field and raises `DataError` naming the file and the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from physhsi.errors import DataError
from physhsi.scene.meshcheck import read_mesh
from physhsi.scene.objects import CATEGORIES, SceneObject, Targets, Vec3
from physhsi.scene.parts import _SIZE_LEN, PART_KINDS, Part

FORMAT = "physhsi-object"
VERSION = 1
OBJECT_JSON = "object.json"
VISUAL_OBJ = "visual.obj"


def save_object(obj: SceneObject, directory: str | Path) -> Path:
    """Writes `obj` to `directory` (created) as object.json + visual.obj; returns the directory path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "name": obj.name,
        "category": obj.category,
        "units": "m",
        "source": obj.source,
        "density": obj.density,
        "mass": obj.mass,
        "com": list(obj.com),
        "inertia": list(obj.inertia),
        "bbox_min": list(obj.bbox_min),
        "bbox_max": list(obj.bbox_max),
        "params": {k: v for k, v in obj.params},
        "parts": [p.to_dict() for p in obj.parts],
        "targets": obj.targets.to_dict(),
    }
    (out / OBJECT_JSON).write_text(json.dumps(doc, indent=1))
    obj.visual.export(out / VISUAL_OBJ, file_type="obj")
    return out


class _Reader:
    """Field accessors that raise DataError('<file>: field <path>: ...')."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, msg: str) -> DataError:
        return DataError(f"{self.path}: field '{where}': {msg}")

    def get(self, doc: dict[str, Any], key: str, where: str = "") -> Any:
        if not isinstance(doc, dict) or key not in doc:
            return self._missing(where + key)
        return doc[key]

    def _missing(self, where: str) -> Any:
        raise self.fail(where, "missing")

    def number(self, v: Any, where: str, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(where, f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.fail(where, f"must be > 0, got {v}")
        return float(v)

    def vector(self, v: Any, n: int, where: str) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            raise self.fail(where, f"expected a list of {n} numbers, got {v!r}"[:200])
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def optional_vector(self, v: Any, n: int, where: str) -> tuple[float, ...] | None:
        return None if v is None else self.vector(v, n, where)

    def string(self, v: Any, where: str, choices: tuple[str, ...] = ()) -> str:
        if not isinstance(v, str) or (choices and v not in choices):
            want = f"one of {list(choices)}" if choices else "a string"
            raise self.fail(where, f"expected {want}, got {v!r}")
        return v


def _part(r: _Reader, d: Any, where: str) -> Part:
    kind = r.string(r.get(d, "kind", where + "."), where + ".kind", PART_KINDS)
    pos = r.vector(r.get(d, "pos", where + "."), 3, where + ".pos")
    quat = r.vector(r.get(d, "quat", where + "."), 4, where + ".quat")
    if not 0.5 < float(np.linalg.norm(quat)) < 1.5:
        raise r.fail(where + ".quat", f"not a unit quaternion: {list(quat)}")
    role = d.get("role", "") if isinstance(d.get("role", ""), str) else ""
    if kind == "mesh":
        verts = r.get(d, "vertices", where + ".")
        if not isinstance(verts, list) or len(verts) < 4:
            raise r.fail(where + ".vertices", "expected a list of at least 4 [x, y, z] vertices")
        arr = np.array([r.vector(v, 3, f"{where}.vertices[{i}]") for i, v in enumerate(verts)])
        return Part(kind, (), pos, quat, arr, role)  # type: ignore[arg-type]
    size = r.vector(r.get(d, "size", where + "."), _SIZE_LEN[kind], where + ".size")
    if min(size) <= 0:
        raise r.fail(where + ".size", f"sizes must be > 0, got {list(size)}")
    return Part(kind, size, pos, quat, None, role)  # type: ignore[arg-type]


def _targets(r: _Reader, d: Any) -> Targets:
    if not isinstance(d, dict):
        raise r.fail("targets", "expected an object")
    pts = _pair(r, d.get("grasp_points"), "targets.grasp_points")
    nrm = _pair(r, d.get("grasp_normals"), "targets.grasp_normals")
    seat = d.get("seat_height")
    return Targets(
        sit=r.optional_vector(d.get("sit"), 3, "targets.sit"),  # type: ignore[arg-type]
        seat_height=None if seat is None else r.number(seat, "targets.seat_height"),
        lie_hip=r.optional_vector(d.get("lie_hip"), 3, "targets.lie_hip"),  # type: ignore[arg-type]
        lie_head=r.optional_vector(d.get("lie_head"), 3, "targets.lie_head"),  # type: ignore[arg-type]
        grasp_points=pts,
        grasp_normals=nrm,
    )


def _pair(r: _Reader, v: Any, where: str) -> tuple[Vec3, Vec3] | None:
    """Reads null or [[x, y, z], [x, y, z]]."""
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != 2:
        raise r.fail(where, "expected two [x, y, z] points")
    a, b = (r.vector(p, 3, f"{where}[{i}]") for i, p in enumerate(v))
    return (a[0], a[1], a[2]), (b[0], b[1], b[2])


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise DataError(f"{path}: object file not found")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise DataError(f"{path}: field '<root>': expected a JSON object")
    return doc


def load_object(directory: str | Path) -> SceneObject:
    """Returns the SceneObject saved in `directory`; raises DataError naming the file and field."""
    path = Path(directory) / OBJECT_JSON
    doc = _read_json(path)
    r = _Reader(path)
    r.string(r.get(doc, "format"), "format", (FORMAT,))
    if r.get(doc, "version") != VERSION:
        raise r.fail("version", f"unsupported version {doc['version']!r} (this build reads {VERSION})")
    r.string(r.get(doc, "units"), "units", ("m",))
    parts_doc = r.get(doc, "parts")
    if not isinstance(parts_doc, list) or not parts_doc:
        raise r.fail("parts", "expected a non-empty list of parts")
    parts = tuple(_part(r, p, f"parts[{i}]") for i, p in enumerate(parts_doc))
    params = r.get(doc, "params")
    if not isinstance(params, dict):
        raise r.fail("params", "expected an object")
    return SceneObject(
        category=r.string(r.get(doc, "category"), "category", CATEGORIES),
        name=r.string(r.get(doc, "name"), "name"),
        parts=parts,
        visual=_load_visual(Path(directory) / VISUAL_OBJ),
        mass=r.number(r.get(doc, "mass"), "mass", positive=True),
        com=r.vector(r.get(doc, "com"), 3, "com"),  # type: ignore[arg-type]
        inertia=r.vector(r.get(doc, "inertia"), 6, "inertia"),  # type: ignore[arg-type]
        bbox_min=r.vector(r.get(doc, "bbox_min"), 3, "bbox_min"),  # type: ignore[arg-type]
        bbox_max=r.vector(r.get(doc, "bbox_max"), 3, "bbox_max"),  # type: ignore[arg-type]
        targets=_targets(r, r.get(doc, "targets")),
        density=r.number(r.get(doc, "density"), "density", positive=True),
        params=tuple(sorted(params.items())),
        source=r.string(r.get(doc, "source"), "source"),
    )


def _load_visual(path: Path) -> trimesh.Trimesh:
    return read_mesh(path, "visual mesh")


def load_objects_dir(root: str | Path) -> list[SceneObject]:
    """Returns every object saved in the subdirectories of `root` (sorted by name) that hold object.json."""
    base = Path(root)
    if not base.is_dir():
        raise DataError(f"{base}: objects directory not found (scene.objects_dir)")
    return [load_object(d) for d in sorted(base.iterdir()) if (d / OBJECT_JSON).is_file()]

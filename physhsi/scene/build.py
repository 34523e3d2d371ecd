"""Assemble a `SceneObject` from collision parts: mass properties from MuJoCo, targets from ray casts."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import mujoco
import numpy as np
import trimesh

from physhsi.scene.meshcheck import Budget
from physhsi.scene.objects import LIE_CATEGORIES, SIT_CATEGORIES, SceneObject, Targets, _v3
from physhsi.scene.parts import Part, quat_to_matrix
from physhsi.scene.targets import compute_targets


def parts_mesh(parts: Sequence[Part]) -> trimesh.Trimesh:
    """Returns all parts' surfaces concatenated into one mesh in the object frame (metres)."""
    mesh = trimesh.util.concatenate([p.mesh() for p in parts])
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def parts_xml(parts: Sequence[Part], density: float = 1000.0, free: bool = False) -> str:
    """Returns a minimal MJCF model of bare `parts` in one body (welded unless `free`), without a floor."""
    assets = "".join(p.mesh_asset_xml(f"m{i}") for i, p in enumerate(parts))
    geoms = "".join(p.geom_xml(f"m{i}" if p.kind == "mesh" else f"g{i}") for i, p in enumerate(parts))
    joint = "<freejoint/>" if free else ""
    return (
        f'<mujoco><compiler inertiafromgeom="true"/><default><geom density="{density:.6g}"/></default>'
        f"<asset>{assets}</asset><worldbody><body>{joint}{geoms}</body></worldbody></mujoco>"
    )


def _mass_properties(parts: Sequence[Part], density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Returns (mass kg, com [3] m, inertia [6] = ixx iyy izz ixy ixz iyz about com) computed by MuJoCo."""
    model = mujoco.MjModel.from_xml_string(parts_xml(parts, density, free=True))
    mass = float(model.body_mass[1])
    rot = quat_to_matrix(model.body_iquat[1])
    full = rot @ np.diag(model.body_inertia[1]) @ rot.T
    inertia = np.array([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]])
    return mass, np.asarray(model.body_ipos[1], dtype=float).copy(), inertia


def assemble(
    category: str,
    name: str,
    parts: Sequence[Part],
    visual: trimesh.Trimesh | None = None,
    density: float = 500.0,
    params: Sequence[tuple[str, Any]] = (),
    source: str = "procedural",
    budget: Budget | None = None,
) -> SceneObject:
    """Returns a complete SceneObject: mass/inertia from the parts at `density` kg/m^3, bbox, and targets.

    `visual` defaults to the parts' own surface mesh. Sit targets are computed for sit categories and
    boxes, lie targets for sofas and beds, grasp targets for boxes. `budget` (if given) is checked
    between the mass properties and the target ray casts.
    """
    parts = tuple(parts)
    if not parts:
        raise ValueError(f"object {name!r} has no collision parts")
    collision = parts_mesh(parts)
    visual = collision.copy() if visual is None else visual
    lo = np.minimum(collision.bounds[0], visual.bounds[0])
    hi = np.maximum(collision.bounds[1], visual.bounds[1])
    mass, com, inertia = _mass_properties(parts, density)
    if budget is not None:
        budget.check("targets")
    obj = SceneObject(
        category=category,
        name=name,
        parts=parts,
        visual=visual,
        mass=mass,
        com=_v3(com),
        inertia=(inertia[0], inertia[1], inertia[2], inertia[3], inertia[4], inertia[5]),
        bbox_min=_v3(lo),
        bbox_max=_v3(hi),
        targets=Targets(),
        density=density,
        params=tuple(params),
        source=source,
    )
    sit = category in SIT_CATEGORIES or category == "box"
    xml = obj.standalone_xml("t", floor=False)
    targets, _ = compute_targets(xml, category, lo, hi, sit, category in LIE_CATEGORIES)
    return replace(obj, targets=targets)

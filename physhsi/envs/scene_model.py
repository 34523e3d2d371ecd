"""Scene templates: the humanoid + one `SceneObject` (+ optional projectiles) compiled once, and their layout.

A template is compiled at object scale 1 and never mutated; each environment copies its model and
rescales / moves the object in place (`physhsi.envs.object_rescale`). The object body is named `object`;
static objects (sit, lie) are welded to the world and moved by editing `model.body_pos/quat` of the private
copy, the carry box is a free body (`object_free`) moved only by contact.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from physhsi.humanoid import mjcf
from physhsi.scene.objects import SceneObject

OBJECT_BODY = "object"
PROJECTILE_PREFIX = "projectile_"
PROJECTILE_RADIUS = 0.07  # m
NUM_MARKERS = 2


def _projectile_xml(k: int, mass: float) -> str:
    # Parked far away; launching switches collisions and gravity on (see physhsi.envs.perturb).
    return (
        f'<body name="{PROJECTILE_PREFIX}{k}" pos="{200 + k} 0 5"><freejoint/>'
        f'<geom type="sphere" size="{PROJECTILE_RADIUS}" mass="{mass:g}" rgba="0.9 0.3 0.1 1"/></body>'
    )


@dataclass(frozen=True)
class SceneLayout:
    """Index layout of a compiled scene (ids into model arrays)."""

    object_body: int
    object_qpos: int  # qpos address of the free object joint, -1 for static objects
    object_dof: int  # qvel address of the free object joint, -1 for static objects
    marker_mocap: tuple[int, ...]
    projectile_bodies: tuple[int, ...]
    projectile_qpos: tuple[int, ...]
    projectile_dof: tuple[int, ...]
    projectile_geoms: tuple[int, ...]

    @staticmethod
    def of(model: mujoco.MjModel, num_projectiles: int) -> SceneLayout:
        """Returns the layout of `model` as built by `build_template`."""
        obj = model.body(OBJECT_BODY).id
        jnt = int(model.body_jntadr[obj])
        free = jnt >= 0
        markers = tuple(
            int(model.body_mocapid[model.body(f"{mjcf.MARKER_PREFIX}{k}").id]) for k in range(NUM_MARKERS)
        )
        pb = tuple(model.body(f"{PROJECTILE_PREFIX}{k}").id for k in range(num_projectiles))
        return SceneLayout(
            object_body=obj,
            object_qpos=int(model.jnt_qposadr[jnt]) if free else -1,
            object_dof=int(model.jnt_dofadr[jnt]) if free else -1,
            marker_mocap=markers,
            projectile_bodies=pb,
            projectile_qpos=tuple(int(model.jnt_qposadr[model.body_jntadr[b]]) for b in pb),
            projectile_dof=tuple(int(model.jnt_dofadr[model.body_jntadr[b]]) for b in pb),
            projectile_geoms=tuple(int(model.body_geomadr[b]) for b in pb),
        )


@dataclass(frozen=True)
class SceneTemplate:
    """One compiled scene: the object (scale 1, object frame), its model and layout. Read-only."""

    obj: SceneObject
    model: mujoco.MjModel
    layout: SceneLayout
    free_object: bool
    num_projectiles: int

    def private_model(self) -> mujoco.MjModel:
        """Returns a deep copy of the template model that one environment may mutate."""
        return copy.deepcopy(self.model)


def build_template(
    obj: SceneObject,
    *,
    free_object: bool,
    num_projectiles: int = 0,
    projectile_mass: float = 1.2,
    timestep: float = mjcf.TIMESTEP,
) -> SceneTemplate:
    """Returns the compiled template of the humanoid with `obj` (and `num_projectiles` parked balls)."""
    # A free object starts away from the humanoid; the first reset places it anyway.
    body = obj.mjcf_body(OBJECT_BODY, pos=(3.0, 0.0, 0.0), free=free_object)
    extra = "\n".join(_projectile_xml(k, projectile_mass) for k in range(num_projectiles))
    xml = mjcf.scene_xml(
        body,
        asset_xml=obj.mjcf_assets(OBJECT_BODY),
        extra_worldbody=extra,
        num_markers=NUM_MARKERS,
        timestep=timestep,
    )
    model = mjcf.compile_model(xml)
    return SceneTemplate(obj, model, SceneLayout.of(model, num_projectiles), free_object, num_projectiles)


def build_templates(objects: Sequence[SceneObject], **kwargs: object) -> list[SceneTemplate]:
    """Returns one template per object (same keyword arguments as `build_template`)."""
    return [build_template(o, **kwargs) for o in objects]  # type: ignore[arg-type]


def object_bbox(obj: SceneObject, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns the object-frame bounding box (lo [3], hi [3]) in metres at `scale`."""
    return np.asarray(obj.bbox_min, float) * scale, np.asarray(obj.bbox_max, float) * scale

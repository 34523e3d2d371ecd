"""Uniform in-place scaling of one object subtree inside a compiled MjModel (no recompilation).

Resets draw a new object scale every episode; recompiling the scene each time would dominate the reset
cost, so each environment owns a private MjModel copy and rescales the object's geometry in place, about
the object's root body frame. For a uniform scale s every length-like field scales by s (geom size, pos,
aabb, rbound, site size/pos, child body pos, inertial pos, body/mesh BVH boxes, mesh vertices), mass by
s^3 and rotational inertia by s^5; this gives the same model as compiling the scaled XML (tested).
"""

from __future__ import annotations

import mujoco
import numpy as np

# Geom sizes are lengths for every type but planes (whose size is rendering grid spacing).
_NO_SIZE = (int(mujoco.mjtGeom.mjGEOM_PLANE),)
# The length-like MjModel fields of the subtree, grouped by the `ObjectScaler` attribute naming their rows
# (body BVH nodes and mesh BVH nodes are both rows of `bvh_aabb`); each scales linearly with s.
_LENGTHS: dict[str, tuple[str, ...]] = {
    "sized_geoms": ("geom_size",),
    "geoms": ("geom_pos", "geom_aabb", "geom_rbound"),
    "sites": ("site_size", "site_pos"),
    "children": ("body_pos",),
    "bodies": ("body_ipos",),
    "bvh_nodes": ("bvh_aabb",),
    "mesh_bvh_nodes": ("bvh_aabb",),
    "vert_rows": ("mesh_vert",),
}


class ObjectScaler:
    """Rescales the subtree rooted at body `root` of `model` (which it mutates) to absolute scale s."""

    def __init__(self, model: mujoco.MjModel, root: int) -> None:
        self.model = model
        parents = model.body_parentid
        bodies = [b for b in range(model.nbody) if self._under(parents, b, root)]
        self.bodies = np.array(bodies, dtype=int)
        self.children = np.array([b for b in bodies if b != root], dtype=int)
        self.geoms = np.flatnonzero(np.isin(model.geom_bodyid, self.bodies))
        self.sites = np.flatnonzero(np.isin(model.site_bodyid, self.bodies))
        sized = ~np.isin(model.geom_type[self.geoms], _NO_SIZE)
        self.sized_geoms = self.geoms[sized]
        meshes = model.geom_dataid[self.geoms[model.geom_type[self.geoms] == mujoco.mjtGeom.mjGEOM_MESH]]
        self.meshes = np.unique(meshes[meshes >= 0])
        self.bvh_nodes = np.concatenate([self._bvh_nodes(b) for b in self.bodies] + [np.zeros(0, int)])
        self.mesh_bvh_nodes = np.concatenate(
            [
                np.arange(model.mesh_bvhadr[m], model.mesh_bvhadr[m] + model.mesh_bvhnum[m])
                for m in self.meshes
            ]
            + [np.zeros(0, int)]
        )
        self.vert_rows = np.concatenate(
            [
                np.arange(model.mesh_vertadr[m], model.mesh_vertadr[m] + model.mesh_vertnum[m])
                for m in self.meshes
            ]
            + [np.zeros(0, int)]
        )
        self._base = self._snapshot()
        self._mass = model.body_mass[self.bodies].copy()
        self._inertia = model.body_inertia[self.bodies].copy()
        self.scale = 1.0
        self.mass_factor = 1.0

    @staticmethod
    def _under(parents: np.ndarray, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = int(parents[body])
        return root == 0

    def _bvh_nodes(self, body: int) -> np.ndarray:
        adr, num = int(self.model.body_bvhadr[body]), int(self.model.body_bvhnum[body])
        return np.arange(adr, adr + num) if adr >= 0 else np.zeros(0, int)

    def _snapshot(self) -> dict[tuple[str, str], np.ndarray]:
        """Returns the scale-1 values of every length field, keyed by (MjModel field, row attribute)."""
        m = self.model
        return {
            (field, rows): getattr(m, field)[getattr(self, rows)].copy()
            for rows, fields in _LENGTHS.items()
            for field in fields
        }

    @property
    def base_mass(self) -> float:
        """Returns the subtree mass (kg) at scale 1 before any mass override."""
        return float(self._mass.sum())

    def apply(self, scale: float, mass: float | None = None) -> None:
        """Sets the subtree to `scale` times its compiled size; `mass` (kg) overrides the s^3 mass scaling.

        The caller must run `mujoco.mj_setConst` (mass changed) and `mj_forward` afterwards.
        """
        if not scale > 0:
            raise ValueError(f"object scale must be > 0, got {scale}")
        m, s = self.model, float(scale)
        for (field, rows), base in self._base.items():
            getattr(m, field)[getattr(self, rows)] = base * s
        k = s**3 if mass is None else float(mass) / max(self.base_mass, 1e-12)
        m.body_mass[self.bodies] = self._mass * k
        m.body_inertia[self.bodies] = self._inertia * k * s**2
        self.scale, self.mass_factor = s, k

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

    def _snapshot(self) -> dict[str, np.ndarray]:
        m = self.model
        return {
            "geom_size": m.geom_size[self.sized_geoms].copy(),
            "geom_pos": m.geom_pos[self.geoms].copy(),
            "geom_aabb": m.geom_aabb[self.geoms].copy(),
            "geom_rbound": m.geom_rbound[self.geoms].copy(),
            "site_size": m.site_size[self.sites].copy(),
            "site_pos": m.site_pos[self.sites].copy(),
            "body_pos": m.body_pos[self.children].copy(),
            "body_ipos": m.body_ipos[self.bodies].copy(),
            "body_mass": m.body_mass[self.bodies].copy(),
            "body_inertia": m.body_inertia[self.bodies].copy(),
            "bvh_aabb": m.bvh_aabb[self.bvh_nodes].copy(),
            "mesh_bvh_aabb": m.bvh_aabb[self.mesh_bvh_nodes].copy(),
            "mesh_vert": m.mesh_vert[self.vert_rows].copy(),
        }

    @property
    def base_mass(self) -> float:
        """Returns the subtree mass (kg) at scale 1 before any mass override."""
        return float(self._base["body_mass"].sum())

    def apply(self, scale: float, mass: float | None = None) -> None:
        """Sets the subtree to `scale` times its compiled size; `mass` (kg) overrides the s^3 mass scaling.

        The caller must run `mujoco.mj_setConst` (mass changed) and `mj_forward` afterwards.
        """
        if not scale > 0:
            raise ValueError(f"object scale must be > 0, got {scale}")
        m, b, s = self.model, self._base, float(scale)
        m.geom_size[self.sized_geoms] = b["geom_size"] * s
        m.geom_pos[self.geoms] = b["geom_pos"] * s
        m.geom_aabb[self.geoms] = b["geom_aabb"] * s
        m.geom_rbound[self.geoms] = b["geom_rbound"] * s
        m.site_size[self.sites] = b["site_size"] * s
        m.site_pos[self.sites] = b["site_pos"] * s
        m.body_pos[self.children] = b["body_pos"] * s
        m.body_ipos[self.bodies] = b["body_ipos"] * s
        m.bvh_aabb[self.bvh_nodes] = b["bvh_aabb"] * s
        m.bvh_aabb[self.mesh_bvh_nodes] = b["mesh_bvh_aabb"] * s
        m.mesh_vert[self.vert_rows] = b["mesh_vert"] * s
        k = s**3 if mass is None else float(mass) / max(self.base_mass, 1e-12)
        m.body_mass[self.bodies] = b["body_mass"] * k
        m.body_inertia[self.bodies] = b["body_inertia"] * k * s**2
        self.scale, self.mass_factor = s, k

"""Offscreen video of vector-env episodes: the `track` camera per env, tiles in a grid, a status border.

Each env's private model gets its own `mujoco.Renderer` (renderers are bound to a model). The task
targets are drawn by the scene's marker spheres (green: sit / hip / box target, magenta: lie head).
A tile's border turns green once its episode has succeeded and red once it has failed (terminated).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from physhsi.envs.core import EnvCore
from physhsi.envs.vec_env import VecEnv
from physhsi.humanoid.mjcf import TRACK_CAMERA

Policy = Callable[[np.ndarray], np.ndarray]  # obs [M, Do] -> actions [M, 28]
SUCCESS_RGB = (40, 200, 60)
FAILURE_RGB = (220, 40, 40)
BORDER_PX = 3
BEACON_RGBA = ((0.1, 0.9, 0.2, 1.0), (0.9, 0.2, 0.9, 1.0))  # as the scene's markers: target, lie head


class EnvRenderer:
    """Renders env `i` of a VecEnv from its tracking camera as uint8 [H, W, 3].

    `cheap` turns shadows and floor reflections off: about 5x faster with software GL (osmesa), which
    is what keeps the training-time preview (`physhsi.evaluation.preview`) cheap.
    """

    def __init__(self, width: int, height: int, cheap: bool = False) -> None:
        self.size = (height, width)
        self.cheap = cheap
        self._renderers: dict[int, mujoco.Renderer] = {}

    def frame(self, env: VecEnv, i: int, beacons: np.ndarray | None = None) -> np.ndarray:
        """Returns the current RGB frame uint8 [H, W, 3] of env `i` (reset it first); `beacons` as in
        `core_frame`."""
        return self.core_frame(env.cores[i], beacons)

    def core_frame(self, core: EnvCore, beacons: np.ndarray | None = None) -> np.ndarray:
        """Returns the current RGB frame uint8 [H, W, 3] of one environment core (one renderer per model).

        `beacons` [K, 3] (world m) adds a large sphere on a pole at each point, in the marker colours:
        the scene's 6 cm target markers vanish in a small far-away picture.
        """
        key = id(core.model)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(core.model, *self.size)
        renderer = self._renderers[key]
        renderer.update_scene(core.data, camera=TRACK_CAMERA)
        if self.cheap:
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        for k, point in enumerate(beacons if beacons is not None else ()):
            add_beacon(renderer.scene, np.asarray(point, float), BEACON_RGBA[k % len(BEACON_RGBA)])
        return renderer.render().copy()

    def close(self) -> None:
        """Releases every offscreen context."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def add_beacon(scene: mujoco.MjvScene, point: np.ndarray, rgba: Sequence[float]) -> None:
    """Appends a 0.15 m sphere at `point` (world m) and a thin pole down to the floor to `scene`."""
    if not np.isfinite(point).all():
        return
    base = np.array([point[0], point[1], 0.0])
    for kind, size in ((mujoco.mjtGeom.mjGEOM_SPHERE, 0.15), (mujoco.mjtGeom.mjGEOM_CAPSULE, 0.03)):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.zeros(9), np.asarray(rgba, np.float32))
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            geom.size[:] = size
            geom.pos[:] = point
            geom.mat[:] = np.eye(3)
        else:
            mujoco.mjv_connector(geom, kind, size, base, point)
        scene.ngeom += 1


def mark_status(frame: np.ndarray, rgb: Sequence[int] | None) -> np.ndarray:
    """Returns `frame` [H, W, 3] with a BORDER_PX border of colour `rgb` (unchanged when None)."""
    if rgb is None:
        return frame
    out = frame.copy()
    b = BORDER_PX
    out[:b], out[-b:], out[:, :b], out[:, -b:] = rgb, rgb, rgb, rgb
    return out


def tile(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Returns the frames [H, W, 3] laid out in a near-square grid (row-major, black padding)."""
    n = len(frames)
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    h, w, _ = frames[0].shape
    grid = np.zeros((rows * h, cols * w, 3), np.uint8)
    for k, f in enumerate(frames):
        r, c = divmod(k, cols)
        grid[r * h : (r + 1) * h, c * w : (c + 1) * w] = f
    return grid


def status_colors(succeeded: np.ndarray, failed: np.ndarray) -> list[tuple[int, int, int] | None]:
    """Returns per-env border colours: green after a success, red after a failure, else None."""
    out: list[tuple[int, int, int] | None] = []
    for s, f in zip(succeeded, failed, strict=True):
        out.append(SUCCESS_RGB if s else FAILURE_RGB if f else None)
    return out


def record(
    env: VecEnv,
    policy: Policy,
    obs: np.ndarray,
    steps: int,
    renderer: EnvRenderer,
    emit: Callable[[np.ndarray], None],
    success_fn: Callable[[VecEnv], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Plays all envs of `env` (auto_reset off) for up to `steps` control steps from `obs` [M, Do] and
    emits one tiled frame per step (the first before any step), `steps` frames in all. Failed envs freeze.

    Stops early once every env has failed. Returns (succeeded [M] bool, failed [M] bool).
    """
    m = env.num_envs
    succeeded, failed = np.zeros(m, bool), np.zeros(m, bool)
    last = [renderer.frame(env, i) for i in range(m)]
    for step in range(steps):
        emit(tile([mark_status(f, c) for f, c in zip(last, status_colors(succeeded, failed), strict=True)]))
        if step == steps - 1 or failed.all():
            break
        was_failed = failed.copy()  # a tile freezes on the frame after its failure
        result = env.step(policy(obs))
        succeeded |= success_fn(env) & ~failed
        failed |= result.terminated & ~succeeded
        last = [last[i] if was_failed[i] else renderer.frame(env, i) for i in range(m)]
        obs = result.obs
    return succeeded, failed

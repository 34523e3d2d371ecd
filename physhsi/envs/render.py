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


class EnvRenderer:
    """Renders env `i` of a VecEnv from its tracking camera as uint8 [H, W, 3].

    `cheap` turns shadows and floor reflections off: about 5x faster with software GL (osmesa), which
    is what keeps the training-time preview (`physhsi.evaluation.preview`) cheap.
    """

    def __init__(self, width: int, height: int, cheap: bool = False) -> None:
        self.size = (height, width)
        self.cheap = cheap
        self._renderers: dict[int, mujoco.Renderer] = {}

    def frame(self, env: VecEnv, i: int) -> np.ndarray:
        """Returns the current RGB frame uint8 [H, W, 3] of env `i` (reset it first)."""
        return self.core_frame(env.cores[i])

    def core_frame(self, core: EnvCore) -> np.ndarray:
        """Returns the current RGB frame uint8 [H, W, 3] of one environment core (one renderer per model)."""
        key = id(core.model)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(core.model, *self.size)
        renderer = self._renderers[key]
        renderer.update_scene(core.data, camera=TRACK_CAMERA)
        if self.cheap:
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return renderer.render().copy()

    def close(self) -> None:
        """Releases every offscreen context."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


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

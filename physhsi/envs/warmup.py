"""Compiles (or loads from numba's cache) every env kernel before the processes that need them start.

The first use of the compiled env kernels (`physhsi.kernels`, `batch_io`) on a machine compiles them,
~10-15 s on one core; later processes load the cache in well under a second. Without a warm-up, every Ray
actor of a fresh install would compile at once and its first fragment would be late. `physhsi train`, the
test session and the container image build call `warm_up()` first. Run as `python -m physhsi.envs.warmup`.
"""

from __future__ import annotations

import time

import numpy as np

from physhsi.config import Config
from physhsi.humanoid import constants


def warm_up(tasks: tuple[str, ...] = ("sit", "lie", "carry")) -> float:
    """Steps a 2-env vector env of each of `tasks` (default: every task family) with float32 and float64
    actions (every compiled signature those envs use); returns the seconds it took."""
    from physhsi.envs.factory import make_vec_env

    t0 = time.perf_counter()
    cfg = Config()
    for task in tasks:
        env = make_vec_env(task, cfg, num_envs=2, seed=0)
        env.reset()
        for dtype in (np.float32, np.float64):
            env.step(np.tile(constants.standing_action(), (2, 1)).astype(dtype))
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"env kernels ready in {warm_up():.1f} s")

"""Scene-interaction environments: 114-D features, task rewards, tasks, the gymnasium env and the vector env.

Entry points: `make_env(task_name, cfg)` (gymnasium) and `make_vec_env(task_name, cfg, num_envs)`.
"""

from collections.abc import Callable
from typing import Any

import numpy as np

from physhsi.config import Config
from physhsi.envs.factory import make_env, make_vec_env
from physhsi.envs.tasks import TASKS, get_task


def observation_dims(cfg: Config) -> tuple[int, int]:
    """Returns (policy obs dim, discriminator obs dim) of cfg's task (see `motion_hooks`)."""
    from physhsi.envs.motion_hooks import observation_dims as dims

    return dims(cfg)


def demo_sampler(cfg: Config) -> Callable[[int, np.random.Generator], np.ndarray]:
    """Returns the discriminator demo sampler of cfg's task and motion dataset (see `motion_hooks`)."""
    from physhsi.envs.motion_hooks import demo_sampler as sampler

    return sampler(cfg)


def rsi_sampler(cfg: Config) -> Any:
    """Returns the reference-state-init sampler of cfg's task, or None when env.rsi_prob is 0."""
    from physhsi.envs.motion_hooks import rsi_sampler as sampler

    return sampler(cfg)


__all__ = ["TASKS", "demo_sampler", "get_task", "make_env", "make_vec_env", "observation_dims", "rsi_sampler"]

"""The env factories: a gymnasium `HSIEnv` or a `VecEnv` of a registered task (`physhsi.envs.tasks`).

They live here, above the task registry and both env classes, so that `tasks` imports neither env.
"""

from __future__ import annotations

from typing import Any

from physhsi.config import Config
from physhsi.envs.hsi_env import HSIEnv
from physhsi.envs.tasks import get_task
from physhsi.envs.vec_env import VecEnv


def make_env(task_name: str, cfg: Config, **kwargs: Any) -> HSIEnv:
    """Returns a gymnasium `HSIEnv` for `task_name` (keyword arguments go to HSIEnv)."""
    return HSIEnv(get_task(task_name), cfg, **kwargs)


def make_vec_env(task_name: str, cfg: Config, num_envs: int | None = None, **kwargs: Any) -> VecEnv:
    """Returns a `VecEnv` of `num_envs` (default cfg.actors.envs_per_actor) environments of `task_name`."""
    return VecEnv(get_task(task_name), cfg, num_envs=num_envs or cfg.actors.envs_per_actor, **kwargs)

"""Scene-interaction environments: 114-D features, task rewards, tasks, the gymnasium env and the vector env.

Entry points: `make_env(task_name, cfg)` (gymnasium) and `make_vec_env(task_name, cfg, num_envs)`.
"""

from physhsi.envs.tasks import TASKS, get_task, make_env, make_vec_env

__all__ = ["TASKS", "get_task", "make_env", "make_vec_env"]

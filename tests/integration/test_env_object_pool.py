"""The vector env's object pool holds only instances with the task's targets (real procedural objects)."""

from __future__ import annotations

from physhsi.config import Config
from physhsi.envs import make_vec_env, objects
from physhsi.scene import families


def test_an_instance_without_lie_targets_is_replaced_not_drawn() -> None:
    cfg = Config()
    # bed_train_022's target search finds no mattress (its lie targets are None); seed 2's pool drew it
    # and every lie reset that picked it raised DataError.
    assert families.make_instance("bed", cfg.scene.seed, "train", 22).targets.lie_hip is None
    pool = objects.object_pool("lie", cfg, 2)
    names = [o.name for o in pool]
    assert "bed_train_022" not in names and len(set(names)) == len(names) == cfg.env.scene_pool_size
    assert all(o.targets.lie_hip is not None and o.targets.lie_head is not None for o in pool)
    env = make_vec_env("lie", cfg, num_envs=6, seed=2)
    env.reset()  # raised DataError before

"""Which `SceneObject`s a vector env compiles: a small seeded pool drawn from the task's training set.

The scene package defines the training set (`cfg.scene.train_instances` procedural instances split over
the task's families); a vector env only needs `cfg.env.scene_pool_size` of them, so this module builds just
the drawn instances (`make_instance`) instead of all of them. Carry tasks use the default box.
"""

from __future__ import annotations

import numpy as np

from physhsi.config import Config
from physhsi.config.invariants import require
from physhsi.errors import ConfigError
from physhsi.scene import families
from physhsi.scene.objects import SceneObject
from physhsi.seeding import derive_seed


def _train_index(task: str, n_train: int) -> list[tuple[str, int]]:
    counts = families.allocate(families.TASK_FAMILIES[task], n_train)
    return [(fam, i) for fam, c in counts.items() for i in range(c)]


def object_pool(task: str, cfg: Config, seed: int) -> list[SceneObject]:
    """Returns the pool of scale-1 objects for `task` ('sit' | 'lie' | 'carry'), reproducible from `seed`."""
    if task == "carry":
        return [families.make_box(cfg.scene.box_size)]
    if task not in families.TASK_FAMILIES:
        raise ConfigError(f"task.name: no object families for task {task!r}")
    require(cfg, "env.scene_pool_size")
    size = cfg.env.scene_pool_size
    index = _train_index(task, cfg.scene.train_instances)
    if not index:
        raise ConfigError(f"scene.train_instances: must be >= 1 for task {task!r}")
    rng = np.random.default_rng(derive_seed(seed, "object_pool", task))
    picks = rng.choice(len(index), size=min(size, len(index)), replace=False)
    pool, taken = [], {int(p) for p in picks}
    spare = (q for q in range(len(index)) if q not in taken)  # replacements, in training-set order
    for p in sorted(taken):
        obj = families.make_instance(index[p][0], cfg.scene.seed, "train", index[p][1])
        # An instance whose target search failed (e.g. a bed whose mattress the ray cast missed) would stop
        # every reset that draws it; the next unpicked instance of the training set takes its place.
        while obj.targets.missing(task):
            q = next(spare, None)
            if q is None:
                raise ConfigError(
                    f"scene.train_instances: no {task} instance with {task} targets to fill the pool"
                )
            obj = families.make_instance(index[q][0], cfg.scene.seed, "train", index[q][1])
        pool.append(obj)
    return pool

"""Procedural object families, their parameter ranges, and the seeded train / held-out test sets.

Each instance's parameters are drawn from its own generator `derive_seed(seed, family, split, index)`,
so an instance never depends on how many others were requested and the "train" and "test" splits come
from independent streams (continuous parameters: disjoint with probability 1; `test_objects` also drops
any test instance whose fingerprint equals a train one). Categories follow the paper (section 5): sit =
regular chairs, armchairs, tables, low stools, high stools, sofas; lie = sofas and beds.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from physhsi.config import SceneConfig
from physhsi.errors import ConfigError
from physhsi.scene import furniture
from physhsi.scene.build import assemble
from physhsi.scene.objects import SceneObject
from physhsi.seeding import derive_seed

Range = tuple[float, float] | tuple[Any, ...]


@dataclass(frozen=True)
class Family:
    """One procedural family: category, builder, density kg/m^3 and parameter ranges.

    ranges: name -> (lo, hi) for a uniform float, or a tuple of choices when `name` is in `choices`.
    """

    name: str
    category: str
    builder: Callable[[Mapping[str, Any]], list[Any]]
    ranges: Mapping[str, Range]
    choices: frozenset[str] = frozenset()
    density: float = 500.0

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """Returns one parameter dict drawn uniformly from the ranges (floats rounded to 1 mm / 0.001)."""
        out: dict[str, Any] = {}
        for key, rng_ in self.ranges.items():
            if key in self.choices:
                out[key] = rng_[int(rng.integers(len(rng_)))]
            else:
                out[key] = round(float(rng.uniform(rng_[0], rng_[1])), 3)
        return out


_LEGS = ("four_square", "four_round", "pedestal")
# fmt: off
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("chair", "chair", furniture.chair, {
            "seat_height": (0.38, 0.52), "seat_width": (0.38, 0.55), "seat_depth": (0.38, 0.52),
            "seat_thick": (0.03, 0.06), "back_height": (0.25, 0.55), "back_tilt": (0.0, 0.35),
            "leg_width": (0.025, 0.045), "leg_style": _LEGS}, frozenset({"leg_style"})),
        Family("armchair", "armchair", furniture.armchair, {
            "seat_height": (0.38, 0.50), "seat_width": (0.48, 0.72), "seat_depth": (0.45, 0.62),
            "cushion": (0.06, 0.16), "back_height": (0.30, 0.55), "back_tilt": (0.0, 0.3),
            "arm_height": (0.12, 0.28), "arm_width": (0.06, 0.18), "leg_style": ("four_square", "solid")},
            frozenset({"leg_style"}), 300.0),
        Family("table", "table", furniture.table, {
            "top_height": (0.55, 0.80), "top_width": (0.6, 1.6), "top_depth": (0.5, 1.0),
            "top_thick": (0.025, 0.06), "leg_width": (0.03, 0.06), "leg_style": _LEGS},
            frozenset({"leg_style"})),
        Family("low_stool", "low_stool", furniture.stool, {
            "seat_height": (0.25, 0.40), "top_radius": (0.15, 0.25), "top_thick": (0.03, 0.07),
            "leg_width": (0.02, 0.04), "round_top": (True, False), "leg_style": (*_LEGS, "solid")},
            frozenset({"leg_style", "round_top"})),
        Family("high_stool", "high_stool", furniture.stool, {
            "seat_height": (0.60, 0.80), "top_radius": (0.15, 0.22), "top_thick": (0.03, 0.06),
            "leg_width": (0.02, 0.035), "footrest_height": (0.2, 0.35), "round_top": (True, False),
            "leg_style": _LEGS}, frozenset({"leg_style", "round_top"})),
        Family("sofa", "sofa", furniture.sofa, {
            "seat_height": (0.38, 0.48), "width": (1.5, 2.3), "seat_depth": (0.55, 0.70),
            "cushion": (0.10, 0.18), "back_height": (0.30, 0.50), "back_thick": (0.15, 0.25),
            "arm_height": (0.10, 0.25), "arm_width": (0.10, 0.22), "cushions": (1, 2, 3),
            "pillow": ("none", "left", "right")}, frozenset({"cushions", "pillow"}), 250.0),
        Family("bed", "bed", furniture.bed, {
            "length": (1.9, 2.2), "width": (0.9, 1.9), "mattress_top": (0.40, 0.70),
            "mattress_thick": (0.15, 0.30), "headboard": (0.0, 0.6), "footboard": (0.0, 0.2),
            "pillow": (True, False), "leg_style": ("four_square", "solid")},
            frozenset({"pillow", "leg_style"}), 250.0),
        Family("box", "box", furniture.box, {
            "size_x": (0.25, 0.75), "size_y": (0.2, 0.55), "size_z": (0.15, 0.45)}, density=100.0),
    )
}
# fmt: on

# Share of each task's instances per family (the paper lists the categories, not the mix).
TASK_FAMILIES: dict[str, dict[str, float]] = {
    "sit": {
        "chair": 0.30,
        "armchair": 0.18,
        "table": 0.10,
        "low_stool": 0.12,
        "high_stool": 0.12,
        "sofa": 0.18,
    },
    "lie": {"bed": 0.6, "sofa": 0.4},
    "carry": {"box": 1.0},
}


def _task_families(task: str) -> dict[str, float]:
    key = "carry" if task.startswith("carry") else task
    if key not in TASK_FAMILIES:
        raise ConfigError(
            f"task.name: unknown task {task!r} for scene objects (sit, lie, carry, carry_weights)"
        )
    return TASK_FAMILIES[key]


def allocate(weights: Mapping[str, float], n: int) -> dict[str, int]:
    """Returns family -> count summing to `n`, proportional to `weights` (largest remainder)."""
    names = list(weights)
    w = np.array([weights[k] for k in names], dtype=float)
    raw = w / w.sum() * n
    counts = np.floor(raw).astype(int)
    for i in np.argsort(-(raw - counts), kind="stable")[: n - counts.sum()]:
        counts[i] += 1
    return {k: int(c) for k, c in zip(names, counts, strict=True)}


def make_instance(family: str, seed: int, split: str, index: int) -> SceneObject:
    """Returns instance `index` of `family` in `split` ('train' | 'test'), reproducible from `seed`."""
    fam = FAMILIES[family]
    params = fam.sample(np.random.default_rng(derive_seed(seed, family, split, index)))
    return assemble(
        fam.category,
        f"{family}_{split}_{index:03d}",
        fam.builder(params),
        density=fam.density,
        params=tuple(sorted(params.items())),
        source=f"procedural:{family}",
    )


def family_objects(family: str, n: int, seed: int = 0, split: str = "train") -> list[SceneObject]:
    """Returns the first `n` instances of one family (for previews and listings)."""
    if family not in FAMILIES:
        raise ConfigError(f"unknown object family {family!r}; choose from {sorted(FAMILIES)}")
    return [make_instance(family, seed, split, i) for i in range(n)]


@functools.lru_cache(maxsize=16)
def _split_objects(task: str, seed: int, n: int, split: str) -> tuple[SceneObject, ...]:
    counts = allocate(_task_families(task), n)
    return tuple(make_instance(f, seed, split, i) for f, c in counts.items() for i in range(c))


def train_objects(task: str, cfg: SceneConfig) -> list[SceneObject]:
    """Returns `cfg.train_instances` procedural training objects for `task` (+ user objects in objects_dir)."""
    objs = list(_split_objects(task, cfg.seed, cfg.train_instances, "train"))
    return objs + user_objects(task, cfg)


def test_objects(task: str, cfg: SceneConfig) -> list[SceneObject]:
    """Returns the held-out set (test_sit_instances for sit, test_lie_instances for lie), disjoint from train."""
    n = cfg.test_lie_instances if task == "lie" else cfg.test_sit_instances
    train = {o.fingerprint() for o in _split_objects(task, cfg.seed, cfg.train_instances, "train")}
    return [o for o in _split_objects(task, cfg.seed, n, "test") if o.fingerprint() not in train]


def user_objects(task: str, cfg: SceneConfig) -> list[SceneObject]:
    """Returns the saved objects in `cfg.objects_dir` whose category belongs to `task` ([] when unset)."""
    if not cfg.objects_dir:
        return []
    from physhsi.scene.io import load_objects_dir

    cats = {FAMILIES[f].category for f in _task_families(task)}
    return [o for o in load_objects_dir(cfg.objects_dir) if o.category in cats]


def make_box(
    size: Sequence[float] = (0.5, 0.35, 0.3), density: float = 100.0, name: str = "box"
) -> SceneObject:
    """Returns a carry box of extents `size` [3] m (density kg/m^3; 100 as TokenHSI) with grasp targets."""
    if len(size) != 3 or min(size) <= 0:
        raise ConfigError(f"scene.box_size: need three positive extents in metres, got {list(size)}")
    params = {"size_x": float(size[0]), "size_y": float(size[1]), "size_z": float(size[2])}
    parts = furniture.box(params)
    return assemble(
        "box", name, parts, density=density, params=tuple(sorted(params.items())), source="procedural:box"
    )


test_objects.__test__ = False  # type: ignore[attr-defined]  # a library function, not a pytest test

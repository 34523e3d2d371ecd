"""The full procedural object sets: 350 distinct sit training instances, held-out sets disjoint from training.

Moved out of the unit tier (issue 15): building the full sit and lie training sets takes ~20 s on one core.
"""

from __future__ import annotations

import pytest

from physhsi.config import SceneConfig
from physhsi.scene.families import test_objects, train_objects
from physhsi.scene.objects import SceneObject


@pytest.fixture(scope="module")
def sit_train() -> list[SceneObject]:
    """The default sit training set, built once for this module."""
    return train_objects("sit", SceneConfig())


def test_train_set_has_350_distinct_instances(sit_train: list[SceneObject]) -> None:
    assert len(sit_train) == 350
    assert len({o.fingerprint() for o in sit_train}) == 350
    assert {o.category for o in sit_train} == {
        "chair",
        "armchair",
        "table",
        "low_stool",
        "high_stool",
        "sofa",
    }


def test_held_out_sets_are_disjoint_from_train(sit_train: list[SceneObject]) -> None:
    cfg = SceneConfig()
    train_fp = {o.fingerprint() for o in sit_train}
    test_sit = test_objects("sit", cfg)
    assert len(test_sit) == 16 and not train_fp & {o.fingerprint() for o in test_sit}
    lie_train = {o.fingerprint() for o in train_objects("lie", cfg)}
    test_lie = test_objects("lie", cfg)
    assert len(test_lie) == 5 and not lie_train & {o.fingerprint() for o in test_lie}
    assert {o.category for o in test_lie} <= {"sofa", "bed"}

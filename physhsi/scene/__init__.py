"""Scene objects: procedural families, the object format, user-mesh import and target computation.

Public names are re-exported lazily (importing a submodule must not pull in every family):
`SceneObject`, `Targets`, `Part`, `train_objects`, `test_objects`, `make_box`, `family_objects`,
`load_object`, `save_object`, `import_mesh`.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "SceneObject": "physhsi.scene.objects",
    "Targets": "physhsi.scene.objects",
    "Part": "physhsi.scene.parts",
    "train_objects": "physhsi.scene.families",
    "test_objects": "physhsi.scene.families",
    "make_box": "physhsi.scene.families",
    "family_objects": "physhsi.scene.families",
    "load_object": "physhsi.scene.io",
    "save_object": "physhsi.scene.io",
    "import_mesh": "physhsi.scene.importer",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Returns the lazily imported public attribute `name`."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'physhsi.scene' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)

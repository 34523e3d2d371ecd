"""Object format: save/load round trip and field-naming errors for corrupt files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from physhsi.errors import DataError
from physhsi.scene.families import family_objects, make_box
from physhsi.scene.io import load_object, load_objects_dir, save_object
from physhsi.scene.objects import SceneObject, Targets
from physhsi.scene.parts import Part


def _with_mesh_part(obj: SceneObject) -> SceneObject:
    from physhsi.scene.build import assemble

    hull = Part("mesh", (), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), np.array(
        [[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0], [0, 0, 0.3], [0.3, 0.3, 0.3]], dtype=float) - [0.15, 0.15, 0], "hull")  # fmt: skip
    return assemble(obj.category, obj.name, (*obj.parts, hull), density=obj.density)


@pytest.mark.parametrize("obj", [family_objects("sofa", 1)[0], make_box((0.4, 0.3, 0.2)),
                                 _with_mesh_part(family_objects("chair", 1)[0])], ids=["sofa", "box", "mesh"])  # fmt: skip
def test_round_trip_preserves_geometry_targets_and_mass(obj: SceneObject, tmp_path: Path) -> None:
    back = load_object(save_object(obj, tmp_path / obj.name))
    assert back.fingerprint() == obj.fingerprint()
    assert back.category == obj.category and back.name == obj.name
    assert back.mass == pytest.approx(obj.mass) and back.inertia == pytest.approx(obj.inertia)
    assert len(back.visual.faces) == len(obj.visual.faces)
    assert back.mjcf_body("x") == obj.mjcf_body("x")
    assert [o.name for o in load_objects_dir(tmp_path)] == [obj.name]


def _corrupt(tmp_path: Path, edit: Any) -> Path:
    d = save_object(family_objects("chair", 1)[0], tmp_path / "obj")
    doc = json.loads((d / "object.json").read_text())
    edit(doc)
    (d / "object.json").write_text(json.dumps(doc))
    return d


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.pop("mass"), "mass"),
        (lambda d: d.update(mass=-2.0), "mass"),
        (lambda d: d.update(category="throne"), "category"),
        (lambda d: d["parts"][0].update(size=[0.1, "wide", 0.1]), r"parts\[0\].size\[1\]"),
        (lambda d: d["parts"][0].update(kind="torus"), r"parts\[0\].kind"),
        (lambda d: d["parts"][2].update(quat=[0, 0, 0, 0]), r"parts\[2\].quat"),
        (lambda d: d["targets"].update(sit=[0.0, 0.1]), "targets.sit"),
        (lambda d: d.update(version=7), "version"),
        (lambda d: d.update(units="ft"), "units"),
        (lambda d: d.update(parts=[]), "parts"),
    ],
)
def test_corrupt_object_file_names_the_field(tmp_path: Path, edit: Any, field: str) -> None:
    d = _corrupt(tmp_path, edit)
    with pytest.raises(DataError, match=rf"object\.json: field '{field}'"):
        load_object(d)


def test_unreadable_json_and_missing_visual_name_the_file(tmp_path: Path) -> None:
    d = save_object(family_objects("chair", 1)[0], tmp_path / "obj")
    (d / "visual.obj").unlink()
    with pytest.raises(DataError, match=r"visual\.obj"):
        load_object(d)
    (d / "object.json").write_text("{not json")
    with pytest.raises(DataError, match=r"object\.json: not valid JSON"):
        load_object(d)
    with pytest.raises(DataError, match="not found"):
        load_object(tmp_path / "nothing")


def test_targets_missing_names_the_fields_a_task_needs() -> None:
    """One rule for "this object can serve the task", used by the object pool, the env and evaluation."""
    chair = Targets(sit=(0.1, 0.0, 0.55), seat_height=0.45)
    half_bed = Targets(lie_hip=(0.0, 0.0, 0.6))
    assert chair.missing("sit") == () and chair.missing("carry") == ()
    assert chair.missing("lie") == ("lie_hip", "lie_head")
    assert half_bed.missing("lie") == ("lie_head",) and half_bed.missing("sit") == ("sit",)

"""Import the real third-party meshes: seat heights vs MANIFEST.md, auto units/up/facing, MuJoCo physics."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from launch.cli.main import main
from physhsi.scene.families import FAMILIES, family_objects
from physhsi.scene.importer import import_mesh
from physhsi.scene.io import load_object
from physhsi.scene.objects import SceneObject

# Seat / mattress heights measured in ../shared/data/MANIFEST.md.
SEATS = [
    ("aws_ChairA_01_collision_m.obj", "chair", 0.40),
    ("aws_ChairD_01_collision_m.obj", "chair", 0.37),
    ("aws_SofaB_01_collision_m.obj", "armchair", 0.44),
    ("aws_Sofa_01_collision_m.obj", "sofa", 0.43),
    ("aws_ChairA_01_visual_m.obj", "chair", 0.40),
    ("aws_SofaB_01_visual_m.obj", "armchair", 0.44),
]


def furniture(shared: Path, name: str) -> Path:
    return shared / "meshes" / "furniture" / name


def drop_body(
    obj: SceneObject, at: tuple[float, float, float], geom: str, seconds: float = 1.5
) -> np.ndarray:
    """Simulates a free body dropped at `at` (object frame) onto the object; returns its final position."""
    xml = obj.standalone_xml("obj").replace(
        "</worldbody>",
        f'<body name="probe" pos="{at[0]} {at[1]} {at[2]}"><freejoint/>{geom}</body></worldbody>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.qvel[:3]) < 0.05  # came to rest
    return data.qpos[:3].copy()


@pytest.mark.parametrize(("mesh", "category", "seat"), SEATS, ids=[s[0][4:-6] for s in SEATS])
def test_imported_seat_height_matches_manifest(
    shared_data: Path, mesh: str, category: str, seat: float
) -> None:
    obj = import_mesh(furniture(shared_data, mesh), category, up="z")
    assert obj.targets.seat_height == pytest.approx(seat, abs=0.05)
    assert obj.bbox_min[2] == pytest.approx(0.0, abs=1e-6)
    assert abs(obj.bbox_min[0] + obj.bbox_max[0]) < 1e-6  # footprint centred


def test_bed_mattress_and_head_toward_headboard(shared_data: Path) -> None:
    bed = import_mesh(furniture(shared_data, "aws_Bed_01_collision_m.obj"), "bed")
    hip, head = bed.targets.lie_hip, bed.targets.lie_head
    assert hip is not None and head is not None
    assert hip[2] - 0.1 == pytest.approx(0.65, abs=0.05)  # on the mattress
    # The headboard is at the file's +y end; facing is normalised so it ends up at -x.
    assert dict(bed.params)["facing_yaw"] == pytest.approx(math.pi / 2)
    assert head[0] < hip[0] - 0.4


def test_auto_units_up_and_facing_recover_a_rotated_cm_file(shared_data: Path, tmp_path: Path) -> None:
    ref = import_mesh(furniture(shared_data, "aws_ChairA_01_collision_m.obj"), "chair", up="z")
    mesh = trimesh.load(furniture(shared_data, "aws_ChairA_01_collision_m.obj"), force="mesh")
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))  # z-up -> y-up
    mesh.apply_scale(100.0)  # metres -> centimetres
    path = tmp_path / "chair_yup_cm.obj"
    mesh.export(path)
    obj = import_mesh(path, "chair")  # units, up and facing all auto
    assert dict(obj.params)["unit_scale"] == 0.01
    np.testing.assert_allclose(obj.size, ref.size, atol=0.01)
    assert obj.targets.seat_height == pytest.approx(ref.targets.seat_height, abs=0.01)
    # Explicit facing -x (ChairA faces -x in its file) gives the same object as auto.
    explicit = import_mesh(
        furniture(shared_data, "aws_ChairA_01_collision_m.obj"), "chair", up="z", facing="-x"
    )
    np.testing.assert_allclose(explicit.targets.sit, ref.targets.sit, atol=1e-6)  # type: ignore[arg-type]
    assert ref.targets.sit[0] > 0  # type: ignore[index]  # backrest behind (-x), seat centre in front


@pytest.mark.parametrize("mesh", ["aws_ChairD_01_collision_m.obj", "aws_SofaB_01_collision_m.obj"])
def test_dropped_sphere_rests_on_imported_seat(shared_data: Path, mesh: str) -> None:
    obj = import_mesh(furniture(shared_data, mesh), "chair", up="z")
    sit = np.asarray(obj.targets.sit)
    final = drop_body(obj, (sit[0], sit[1], sit[2] + 0.05), '<geom type="sphere" size="0.1" density="1000"/>')
    assert final[2] == pytest.approx(sit[2], abs=0.03)  # sphere centre rests one hip offset above the seat
    assert np.linalg.norm(final[:2] - sit[:2]) < 0.05


@pytest.mark.parametrize("family", [f for f in FAMILIES if f not in ("bed", "box")])
def test_pelvis_capsule_rests_on_procedural_sit_target(family: str) -> None:
    obj = family_objects(family, 1, seed=7)[0].scaled(0.9)
    sit = np.asarray(obj.targets.sit)
    capsule = '<geom type="capsule" size="0.09 0.1" quat="0.7071 0.7071 0 0" density="1000"/>'
    final = drop_body(obj, (sit[0], sit[1], sit[2] + 0.05), capsule)
    assert final[2] == pytest.approx(sit[2] - 0.01, abs=0.02)
    assert np.linalg.norm(final[:2] - sit[:2]) < 0.05


def test_free_box_falls_and_settles_on_floor() -> None:
    from physhsi.scene.families import make_box

    box = make_box((0.4, 0.3, 0.2))
    model = mujoco.MjModel.from_xml_string(
        box.standalone_xml("b", free=True).replace('pos="0 0 0"', 'pos="0 0 0.3"', 1)
    )
    data = mujoco.MjData(model)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert data.qpos[2] == pytest.approx(0.0, abs=0.01)  # body origin is the box's floor centre
    assert model.body_mass[1] == pytest.approx(box.mass)


def test_cli_import_list_and_preview(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "chairA"
    mesh = str(furniture(shared_data, "aws_ChairA_01_collision_m.obj"))
    assert main(["objects", "import", mesh, "--category", "chair", "--up", "z", "--out", str(out)]) == 0
    assert load_object(out).targets.seat_height == pytest.approx(0.40, abs=0.05)
    assert main(["objects", "import", mesh, "--category", "throne", "--out", str(tmp_path / "x")]) == 2
    assert "--category" in capsys.readouterr().err
    assert main(["objects", "list"]) == 0
    assert "high_stool" in capsys.readouterr().out
    sheet = tmp_path / "sheet.png"
    assert main(["objects", "preview", "--family", "bed", "--count", "3", "--out", str(sheet)]) == 0
    import imageio.v3 as iio

    img = iio.imread(sheet)
    assert img.shape[0] > 100 and img.shape[1] > 300
    assert img[..., :3].std() > 5  # something was drawn


def test_box_mesh_import_gets_grasp_sides(shared_data: Path) -> None:
    box = import_mesh(shared_data / "meshes" / "box" / "geom" / "mesh.obj", "box")
    np.testing.assert_allclose(box.size, [0.5, 0.5, 0.7], atol=1e-6)
    assert len(box.parts) == 1 and box.parts[0].kind == "mesh"  # convex: one hull piece
    pts = np.asarray(box.targets.grasp_points)
    np.testing.assert_allclose(pts, [[0, 0.25, 0.35], [0, -0.25, 0.35]], atol=1e-3)
    assert box.targets.sit[2] == pytest.approx(0.8, abs=0.01)  # type: ignore[index]  # top 0.7 + 0.1, as config.json


ORIENT_CASES = [(m, c) for m, c, _ in SEATS] + [
    ("aws_Bed_01_collision_m.obj", "bed"), ("aws_Bed_01_visual_m.obj", "bed"),
    ("aws_ChairD_01_visual_m.obj", "chair"), ("aws_Sofa_01_visual_m.obj", "sofa"),
]  # fmt: skip


@pytest.mark.parametrize(("mesh", "category"), ORIENT_CASES, ids=[c[0][4:-6] for c in ORIENT_CASES])
def test_real_meshes_in_every_axis_and_unit_are_recognised(
    shared_data: Path, mesh: str, category: str
) -> None:
    from physhsi.scene.meshcheck import load_mesh
    from physhsi.scene.orient import UNIT_SCALES, infer_orientation, up_rotation

    base = load_mesh(furniture(shared_data, mesh))
    for up in ("+z", "-z", "+y", "-y", "+x", "-x"):
        for unit, scale in UNIT_SCALES.items():
            m = base.copy()
            m.vertices = (base.vertices @ up_rotation(up)) / scale  # the file the importer must undo
            o = infer_orientation(m, category)
            assert (o.up, o.unit, o.warning) == (up, unit, None), f"{up} {unit}: {o.why}"

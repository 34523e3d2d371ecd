"""Convex decomposition pieces and import helpers (units, centring), repair of open components, and
flat or sheet-thin parts that MuJoCo would reject."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from physhsi.errors import DataError
from physhsi.scene.decompose import MAX_COMPONENTS, MIN_THICKNESS, convex_parts, greedy_boxes, solid_volume
from physhsi.scene.importer import centre_on_floor, checked_parts, import_mesh
from physhsi.scene.parts import Part, rotate_part_z


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_greedy_boxes_tile_the_occupancy_exactly(seed: int) -> None:
    occ = np.random.default_rng(seed).random((9, 7, 6)) < 0.6
    cover = np.zeros(occ.shape, dtype=int)
    boxes = greedy_boxes(occ)
    for i0, j0, k0, i1, j1, k1 in boxes:
        cover[i0 : i1 + 1, j0 : j1 + 1, k0 : k1 + 1] += 1
    np.testing.assert_array_equal(cover, occ.astype(int))  # covered once, nothing outside
    assert len(boxes) < occ.sum()  # merging happened


def test_convex_component_stays_one_hull_and_concave_one_becomes_boxes() -> None:
    cube = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    parts = convex_parts(cube)
    assert len(parts) == 1 and parts[0].kind == "mesh"
    # A closed L-shaped prism (one component) fills 0.2 / 0.28 of its hull: it must become voxel boxes.
    ell = _l_prism()
    assert ell.is_watertight
    pieces = convex_parts(ell, pitch=0.05)
    assert len(pieces) > 1 and all(p.kind == "box" for p in pieces)
    notch = np.array([0.45, 0.45, 0.1])  # inside the hull, outside the L
    for p in pieces:
        lo, hi = p.mesh().bounds
        assert not np.all((lo <= notch) & (notch <= hi))


def _l_prism() -> trimesh.Trimesh:
    """A closed L-shaped prism 0.2 m high (outline 0.6 x 0.6 with a 0.4 x 0.4 notch)."""
    outline = np.array([[0, 0], [0.6, 0], [0.6, 0.2], [0.2, 0.2], [0.2, 0.6], [0, 0.6]], dtype=float)
    verts = np.vstack([np.c_[outline, np.zeros(6)], np.c_[outline, np.full(6, 0.2)]])
    cap = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]  # fan from the reflex corner
    faces = [tuple(reversed(f)) for f in cap] + [(a + 6, b + 6, c + 6) for a, b, c in cap]
    for i in range(6):
        j = (i + 1) % 6
        faces += [(i, j, j + 6), (i, j + 6, i + 6)]
    mesh = trimesh.Trimesh(verts, np.array(faces))
    mesh.fix_normals()
    return mesh


def test_diagonal_sliver_is_not_kept_as_a_hull() -> None:
    # 0.4 m wide in every bbox axis but only 2 mm thick: MuJoCo rejects such a hull's volume.
    slab = trimesh.creation.box(extents=[0.6, 0.6, 0.002])
    slab.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 4, [1, 1, 0]))
    assert min(slab.extents) > 0.1
    parts = convex_parts(slab, pitch=0.02)
    assert parts and all(p.kind == "box" for p in parts)


def test_many_components_are_voxelized_together_and_mujoco_misfits_become_boxes() -> None:
    cubes = [trimesh.creation.box(extents=[0.05] * 3) for _ in range(MAX_COMPONENTS + 10)]
    for i, c in enumerate(cubes):
        c.apply_translation([0.06 * (i % 10), 0.06 * (i // 10), 0.0])
    merged = trimesh.util.concatenate(cubes)
    assert isinstance(merged, trimesh.Trimesh)
    parts = convex_parts(merged, pitch=0.025)
    assert 0 < len(parts) < MAX_COMPONENTS and all(p.kind == "box" for p in parts)
    # A hull with near-zero volume that slipped through: MuJoCo refuses it, the importer boxes it.
    flat = Part("mesh", (), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0.01, 0.01, 1e-12]]), "hull")  # fmt: skip
    fixed = checked_parts([flat], "x.obj", 0.02)
    assert [p.kind for p in fixed] == ["box"]
    assert min(fixed[0].size) == pytest.approx(MIN_THICKNESS / 2)  # a plate, 5 mm thick
    with pytest.raises(DataError, match=r"x\.obj: no collision geometry"):
        checked_parts([], "x.obj", 0.02)


def test_centre_on_floor_and_quarter_turn_of_parts() -> None:
    m = trimesh.creation.box(extents=[1.0, 0.5, 0.3])
    m.apply_translation([3.0, -2.0, 1.0])
    c = centre_on_floor(m)
    np.testing.assert_allclose(c.bounds, [[-0.5, -0.25, 0.0], [0.5, 0.25, 0.3]], atol=1e-9)
    part = Part("box", (0.5, 0.1, 0.2), (1.0, 0.0, 0.2))
    turned = rotate_part_z(part, np.pi / 2).mesh()
    np.testing.assert_allclose(turned.bounds, [[-0.1, 0.5, 0.0], [0.1, 1.5, 0.4]], atol=1e-9)


def test_open_or_miswound_box_is_repaired_into_one_hull() -> None:
    cube = trimesh.creation.box(extents=[0.4, 0.3, 0.2])
    open_cube = trimesh.Trimesh(cube.vertices, cube.faces[2:], process=False)  # one quad hole
    assert not open_cube.is_watertight
    assert solid_volume(open_cube) == pytest.approx(0.024, rel=1e-6)
    flipped = trimesh.Trimesh(cube.vertices, np.vstack([cube.faces[:6], cube.faces[6:, ::-1]]), process=False)
    assert not flipped.is_winding_consistent
    assert solid_volume(flipped) == pytest.approx(0.024, rel=1e-6)
    for mesh in (open_cube, flipped):
        parts = convex_parts(mesh)
        assert [p.kind for p in parts] == ["mesh"]
    sheet = trimesh.Trimesh(cube.vertices, cube.faces[:2], process=False)  # one face: encloses nothing
    assert solid_volume(sheet) is None


def _quad(corners: list[list[float]]) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.array(corners, dtype=float), [[0, 1, 2], [0, 2, 3]], process=False)


def test_zero_thickness_panels_become_5_mm_plates() -> None:
    parts = convex_parts(sheet_chair(), pitch=0.02)
    assert [p.kind for p in parts].count("mesh") == 4  # the legs
    (seat,) = [p.mesh().bounds for p in parts if p.kind == "box" and p.size[2] < MIN_THICKNESS]
    np.testing.assert_allclose(seat, [[-0.24, -0.23, 0.45 - MIN_THICKNESS], [0.25, 0.23, 0.45]], atol=1e-9)
    (back,) = [p.mesh().bounds for p in parts if p.kind == "box" and p.size[0] < MIN_THICKNESS]
    half = MIN_THICKNESS / 2  # a vertical sheet grows about its plane
    np.testing.assert_allclose(back, [[-0.25 - half, -0.23, 0.45], [-0.25 + half, 0.23, 0.9]], atol=1e-9)
    rug = _quad([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])  # on the floor: grown upward
    lo, hi = convex_parts(rug, pitch=0.05)[0].mesh().bounds
    assert (lo[2], hi[2]) == pytest.approx((0.0, MIN_THICKNESS))


def sheet_chair() -> trimesh.Trimesh:
    """A chair (m, z up) whose seat and backrest are separate zero-thickness quads (1 cm apart, as the
    panels of a low-poly model), on four box legs."""
    legs = [trimesh.creation.box(extents=[0.04, 0.04, 0.45]) for _ in range(4)]
    for leg, (x, y) in zip(legs, [(-0.23, -0.21), (-0.23, 0.21), (0.23, -0.21), (0.23, 0.21)], strict=True):
        leg.apply_translation([x, y, 0.225])
    seat = _quad([[-0.24, -0.23, 0.45], [0.25, -0.23, 0.45], [0.25, 0.23, 0.45], [-0.24, 0.23, 0.45]])
    back = _quad([[-0.25, -0.23, 0.45], [-0.25, 0.23, 0.45], [-0.25, 0.23, 0.9], [-0.25, -0.23, 0.9]])
    mesh = trimesh.util.concatenate([*legs, seat, back])
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def test_chair_of_zero_thickness_panels_imports_and_compiles(tmp_path: Path) -> None:
    """MuJoCo rejects the flat seat and back as meshes; they import as 5 mm plates with a plate's mass."""
    path = tmp_path / "sheet_chair.obj"
    sheet_chair().export(path)
    obj = import_mesh(path, "chair", density=300.0)
    assert obj.targets.seat_height == pytest.approx(0.45, abs=0.01)
    tops = [p.mesh().bounds[1][2] for p in obj.parts]
    assert max(tops) == pytest.approx(0.90, abs=0.01)  # the backrest is collision geometry too
    legs, seat, back = 4 * 0.04 * 0.04 * 0.45, 0.49 * 0.46 * MIN_THICKNESS, 0.46 * 0.45 * MIN_THICKNESS
    assert obj.mass == pytest.approx(300.0 * (legs + seat + back), rel=0.1)
    xml = tmp_path / "chair.xml"
    xml.write_text(obj.standalone_xml("chair", free=True))
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.body_mass[1] == pytest.approx(obj.mass)

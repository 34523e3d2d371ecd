"""Procedural families: set sizes, disjoint held-out sets, reproducibility, targets on real surfaces."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from physhsi.config import SceneConfig
from physhsi.errors import ConfigError
from physhsi.scene.build import parts_mesh
from physhsi.scene.families import FAMILIES, allocate, family_objects, make_box, train_objects
from physhsi.scene.objects import HIP_ABOVE_SURFACE


def top_surface_z(mesh: trimesh.Trimesh, x: float, y: float) -> float:
    """Highest z where the vertical line through (x, y) crosses a triangle (numpy, independent of MuJoCo)."""
    tri = mesh.triangles
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, p = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2], np.array([x, y]) - a[:, :2]
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    ok = np.abs(den) > 1e-12
    u = np.where(ok, (p[:, 0] * v1[:, 1] - v1[:, 0] * p[:, 1]) / np.where(ok, den, 1), -1)
    v = np.where(ok, (v0[:, 0] * p[:, 1] - p[:, 0] * v0[:, 1]) / np.where(ok, den, 1), -1)
    inside = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
    z = a[:, 2] + u * (b[:, 2] - a[:, 2]) + v * (c[:, 2] - a[:, 2])
    return float(z[inside].max()) if inside.any() else float("nan")


def test_same_seed_same_objects_other_seed_differs() -> None:
    a = [o.fingerprint() for o in family_objects("armchair", 4, seed=3)]
    b = [o.fingerprint() for o in family_objects("armchair", 4, seed=3)]
    c = [o.fingerprint() for o in family_objects("armchair", 4, seed=4)]
    assert a == b
    assert not set(a) & set(c)


def test_allocation_sums_and_unknown_task_is_a_config_error() -> None:
    assert sum(allocate({"a": 0.3, "b": 0.3, "c": 0.4}, 17).values()) == 17
    with pytest.raises(ConfigError, match=r"task\.name"):
        train_objects("dance", SceneConfig(train_instances=4))


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "box"])
def test_sit_and_lie_targets_lie_on_the_collision_surface(family: str) -> None:
    for obj in family_objects(family, 5, seed=11):
        surface = parts_mesh(obj.parts)
        t = obj.targets
        if t.sit is not None:
            assert t.seat_height is not None
            assert t.sit[2] == pytest.approx(t.seat_height + HIP_ABOVE_SURFACE)
            # The seat really is there: an independent triangle ray test agrees within 1.5 cm.
            assert top_surface_z(surface, t.sit[0], t.sit[1]) == pytest.approx(t.seat_height, abs=0.015)
            assert 0.2 < t.seat_height < 0.85
        for pt in (t.lie_hip, t.lie_head):
            if pt is not None:
                assert top_surface_z(surface, pt[0], pt[1]) == pytest.approx(pt[2] - 0.1, abs=0.015)
        if obj.category in ("chair", "armchair", "table", "low_stool", "high_stool", "sofa"):
            assert t.sit is not None
        if obj.category in ("bed", "sofa"):
            assert t.lie_hip is not None and t.lie_head is not None
            gap = np.linalg.norm(np.subtract(t.lie_head, t.lie_hip)[:2])
            assert gap == pytest.approx(0.46, abs=1e-6)


def test_bed_head_points_at_headboard_and_sofa_lies_along_back() -> None:
    for bed in family_objects("bed", 6, seed=2):
        assert bed.targets.lie_head[0] < bed.targets.lie_hip[0]  # type: ignore[index]  # headboard at -x
    for sofa in family_objects("sofa", 6, seed=2):
        hip, head = np.asarray(sofa.targets.lie_hip), np.asarray(sofa.targets.lie_head)
        assert abs(head[0] - hip[0]) < 1e-6 and abs(head[1] - hip[1]) > 0.4  # along y, the backrest


def test_box_grasp_points_are_side_centres_with_outward_normals() -> None:
    box = make_box((0.5, 0.4, 0.3))
    pts, nrm = np.asarray(box.targets.grasp_points), np.asarray(box.targets.grasp_normals)
    np.testing.assert_allclose(pts, [[0, 0.2, 0.15], [0, -0.2, 0.15]], atol=1e-6)
    np.testing.assert_allclose(nrm, [[0, 1, 0], [0, -1, 0]], atol=1e-6)
    assert box.mass == pytest.approx(0.5 * 0.4 * 0.3 * 100.0)
    with pytest.raises(ConfigError, match="box_size"):
        make_box((0.5, -1.0, 0.3))


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_compiles_static_and_free_scaled(family: str) -> None:
    obj = family_objects(family, 1, seed=5)[0]
    for free in (False, True):
        xml = (
            f"<mujoco><asset>{obj.mjcf_assets('o', 1.2)}</asset><worldbody>"
            f"{obj.mjcf_body('o', pos=(1, 2, 0), quat=(0.7071, 0, 0, 0.7071), scale=1.2, free=free)}"
            "</worldbody></mujoco>"
        )
        model = mujoco.MjModel.from_xml_string(xml)
        assert model.ngeom == len(obj.parts)
        assert model.njnt == (1 if free else 0)
        if free:
            assert model.body_mass[1] == pytest.approx(obj.mass * 1.2**3, rel=1e-4)


def test_scaled_keeps_hip_offset_and_scales_mass() -> None:
    obj = family_objects("chair", 1, seed=1)[0]
    big = obj.scaled(1.2)
    assert big.targets.seat_height == pytest.approx(obj.targets.seat_height * 1.2)  # type: ignore[operator]
    assert big.targets.sit[2] - big.targets.seat_height == pytest.approx(HIP_ABOVE_SURFACE)  # type: ignore[index,operator]
    assert big.mass == pytest.approx(obj.mass * 1.2**3)
    np.testing.assert_allclose(big.size, obj.size * 1.2, rtol=1e-9)

"""The mesh evidence orientation scoring uses, one function at a time: the top support surface, whether
the pose stands, and mirror symmetry; and the scoring view that bounds their cost."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from physhsi.scene.orient import MAX_VIEW_VERTICES, ScoringView, _asymmetry, _stable, _top_surface
from tests.support.meshes import chair


def _upright(
    mesh: trimesh.Trimesh, angle: float = 0.0, axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray, float]:
    """Returns (vertices [V, 3], surface centroid [3], height) of `mesh` turned by `angle` rad about
    `axis` and put on the floor (z = 0), as `orient._evidence` passes them."""
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))
    m.apply_translation([0.0, 0.0, -m.bounds[0][2]])
    return np.asarray(m.vertices), np.asarray(m.centroid), float(m.extents[2])


def test_top_surface_finds_the_seat_and_nothing_on_a_mat() -> None:
    samples = np.asarray(trimesh.sample.sample_surface(chair(), 6000, seed=0)[0])
    frac = _top_surface(samples, 0.90)
    assert frac is not None and frac * 0.90 == pytest.approx(0.45, abs=0.90 / 30)
    mat = np.random.default_rng(0).uniform([0, 0, 0], [1, 1, 0.05], (500, 3))  # all below 10 % of 1 m
    assert _top_surface(mat, 1.0) is None
    assert _top_surface(samples, 0.0) is None


def test_stable_upright_chair_but_not_upside_down_or_on_an_edge() -> None:
    verts, centroid, height = _upright(chair())
    assert _stable(verts, centroid, height)
    verts, centroid, height = _upright(chair(), np.pi)  # on the backrest's top edge and the seat front
    assert not _stable(verts, centroid, height)
    cube = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    verts, centroid, height = _upright(cube, np.pi / 4, (0.0, 1.0, 0.0))  # one edge on the floor: collinear
    assert not _stable(verts, centroid, height)


def test_asymmetry_is_zero_for_a_mirror_pair_and_high_for_noise() -> None:
    pts = np.random.default_rng(1).uniform(-0.5, 0.5, (1000, 3))
    pts[:, 0] = np.abs(pts[:, 0]) + 0.1
    mirrored = np.vstack([pts, pts * [-1.0, 1.0, 1.0]])  # symmetric about the x = 0 plane
    assert _asymmetry(mirrored) == 0.0
    assert _asymmetry(pts) > 0.5  # one-sided noise: few mirror partners in any vertical plane
    chair_samples = np.asarray(trimesh.sample.sample_surface(chair(), 4000, seed=0)[0])
    assert _asymmetry(chair_samples) < 0.15  # the chair is symmetric left-right


def test_scoring_view_keeps_the_bounds_and_caps_the_vertices() -> None:
    big = chair()
    for _ in range(5):
        big = big.subdivide()
    view = ScoringView.of(big)
    np.testing.assert_allclose(view.lo, big.bounds[0])
    np.testing.assert_allclose(view.hi, big.bounds[1])
    assert len(view.vertices) <= min(len(big.vertices), MAX_VIEW_VERTICES)
    assert len(view.samples) == 6000
    np.testing.assert_allclose(view.centroid, big.centroid, atol=1e-9)

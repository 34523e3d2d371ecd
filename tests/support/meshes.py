"""Upright test furniture meshes (z up, metres, facing +x) and a writer that tips and rescales them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from physhsi.scene.orient import up_rotation


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    lo_a, hi_a = np.array(lo), np.array(hi)
    return trimesh.creation.box(
        extents=hi_a - lo_a, transform=trimesh.transformations.translation_matrix((lo_a + hi_a) / 2)
    )


def _concat(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    mesh = trimesh.util.concatenate(parts)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def chair() -> trimesh.Trimesh:
    """A 0.50 x 0.46 x 0.90 m chair facing +x: seat top 0.45 m, backrest at -x, four legs."""
    parts = [_box((-0.25, -0.23, 0.41), (0.25, 0.23, 0.45)), _box((-0.25, -0.23, 0.45), (-0.21, 0.23, 0.90))]
    parts += [_box((x, y, 0.0), (x + 0.04, y + 0.04, 0.41)) for x in (-0.25, 0.21) for y in (-0.23, 0.19)]
    return _concat(parts)


def sofa(length: float = 2.0) -> trimesh.Trimesh:
    """A 0.90 x `length` x 0.85 m sofa facing +x: base, seat top 0.42 m, backrest at -x, two armrests."""
    w = length / 2
    return _concat([
        _box((-0.45, -w, 0.05), (0.45, w, 0.42)), _box((-0.45, -w, 0.42), (-0.25, w, 0.85)),
        _box((-0.25, -w, 0.42), (0.45, 0.15 - w, 0.62)), _box((-0.25, w - 0.15, 0.42), (0.45, w, 0.62)),
        *[_box((x, y, 0.0), (x + 0.05, y + 0.05, 0.05)) for x in (-0.45, 0.40) for y in (-w, w - 0.05)],
    ])  # fmt: skip


def bed() -> trimesh.Trimesh:
    """A 2.10 x 1.40 x 1.00 m bed: frame on legs, mattress top 0.55 m, headboard at -x."""
    return _concat([
        _box((-1.05, -0.7, 0.15), (1.05, 0.7, 0.35)), _box((-1.0, -0.68, 0.35), (1.05, 0.68, 0.55)),
        _box((-1.05, -0.7, 0.35), (-1.0, 0.7, 1.0)),
        *[_box((x, y, 0.0), (x + 0.06, y + 0.06, 0.15)) for x in (-1.05, 0.99) for y in (-0.7, 0.64)],
    ])  # fmt: skip


def write(mesh: trimesh.Trimesh, path: Path, up: str, factor: float) -> Path:
    """Writes `mesh` to `path` as a file whose up axis is `up`, scaled by `factor`; returns `path`."""
    out = mesh.copy()
    rot = np.eye(4)
    rot[:3, :3] = up_rotation(up).T
    out.apply_transform(rot)
    out.apply_scale(factor)
    out.export(path)
    return path

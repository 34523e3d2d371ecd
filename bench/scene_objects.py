"""Benchmark: cost of procedural object generation (ray-cast targets vs geometry only) and mesh import.

Usage: .venv/bin/python bench/scene_objects.py [--quick]
Prints ms per object for each family, with and without the target ray casts (ratio in the same run), and
the import time / collision part count / seat height of each shared furniture mesh when ../shared/data exists.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from physhsi.scene.build import _mass_properties, parts_mesh
from physhsi.scene.families import FAMILIES, make_instance
from physhsi.scene.importer import import_mesh
from physhsi.seeding import derive_seed

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "meshes" / "furniture"


def time_family(name: str, n: int) -> tuple[float, float]:
    """Returns (ms per object geometry + mass only, ms per full object with targets)."""
    fam = FAMILIES[name]
    t0 = time.perf_counter()
    for i in range(n):
        params = fam.sample(np.random.default_rng(derive_seed(0, name, "train", i)))
        parts = fam.builder(params)
        parts_mesh(parts)
        _mass_properties(parts, fam.density)
    base = (time.perf_counter() - t0) / n * 1e3
    t0 = time.perf_counter()
    for i in range(n):
        make_instance(name, 0, "train", i)
    full = (time.perf_counter() - t0) / n * 1e3
    return base, full


def main() -> None:
    """Runs the benchmark and prints a markdown table."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 10 if args.quick else 50
    print("| family | geometry+mass ms | full (with targets) ms | ratio |\n|---|---|---|---|")
    for name in FAMILIES:
        base, full = time_family(name, n)
        print(f"| {name} | {base:.1f} | {full:.1f} | {full / base:.2f} |")
    if not SHARED.is_dir():
        return
    print("\n| mesh | import s | parts | seat m |\n|---|---|---|---|")
    for path in sorted(SHARED.glob("*_collision_m.obj")):
        category = "bed" if "Bed" in path.name else "sofa" if "Sofa_" in path.name else "chair"
        t0 = time.perf_counter()
        obj = import_mesh(path, category, up="z")
        seat = "-" if obj.targets.seat_height is None else f"{obj.targets.seat_height:.3f}"
        print(f"| {path.name} | {time.perf_counter() - t0:.2f} | {len(obj.parts)} | {seat} |")


if __name__ == "__main__":
    main()

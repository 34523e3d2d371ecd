"""Furniture in any units and axes: box-built chairs / sofas / beds with known seat heights, rotated and
scaled here, must import upright at their true size; broken meshes fail in one line naming the file."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from launch.cli.main import main
from physhsi.errors import DataError
from physhsi.scene.importer import import_mesh
from physhsi.scene.orient import UNIT_SCALES
from tests.support.meshes import bed, chair, sofa, write

SEAT = {"chair": 0.45, "sofa": 0.42, "bed": 0.55}  # true seat / mattress top (m)


BUILDERS = {"chair": chair, "sofa": sofa, "bed": bed, "couch": lambda: sofa(3.4)}
# Inverse of the importer's fix: a file whose up axis is `up` holds R(up)^T applied to the z-up object.
FACTORS = {**{u: 1 / s for u, s in UNIT_SCALES.items()}, "arbitrary": 0.02}


@pytest.mark.parametrize("up", ["+z", "-z", "+y", "-y", "+x", "-x"])
@pytest.mark.parametrize("unit", list(FACTORS))
def test_chair_in_any_axis_and_unit_recovers_its_seat(up: str, unit: str, tmp_path: Path) -> None:
    path = write(chair(), tmp_path / "chair.obj", up, FACTORS[unit])
    lines: list[str] = []
    obj = import_mesh(path, "chair", report=lines.append)
    params = dict(obj.params)
    assert params["up"] == up, lines
    assert params["units"] == unit, lines
    assert obj.targets.seat_height == pytest.approx(SEAT["chair"], abs=0.03)
    assert obj.size[2] == pytest.approx(0.90, abs=0.02)
    assert lines[0].startswith(f"{path}: up={up} (score ") and not any("warning" in ln for ln in lines)


@pytest.mark.parametrize(("category", "up", "unit"), [("sofa", "+z", "cm"), ("sofa", "+y", "inch"),
                         ("sofa", "-x", "mm"), ("couch", "+z", "cm"), ("couch", "-y", "inch"), ("bed", "+y", "cm"), ("bed", "+z", "m"), ("bed", "-y", "mm")])  # fmt: skip
def test_sofa_and_bed_come_out_upright(category: str, up: str, unit: str, tmp_path: Path) -> None:
    path = write(BUILDERS[category](), tmp_path / f"{category}.obj", up, FACTORS[unit])
    kind = "sofa" if category == "couch" else category  # a 3.4 m long sofa, like the report's
    obj = import_mesh(path, kind)
    assert (dict(obj.params)["up"], dict(obj.params)["units"]) == (up, unit)
    hip = obj.targets.lie_hip
    assert hip is not None  # both can be lain on
    surface = obj.targets.seat_height if kind == "sofa" else hip[2] - 0.1  # hip target: 0.1 m above
    assert surface == pytest.approx(SEAT[kind], abs=0.03)
    assert max(obj.size[:2]) == pytest.approx({"sofa": 2.0, "couch": 3.4, "bed": 2.1}[category], abs=0.03)


def test_arbitrary_units_print_the_scale_and_overrides_win(tmp_path: Path) -> None:
    path = write(chair(), tmp_path / "chair.obj", "+y", 20.0)  # 18 units tall, as the report
    lines: list[str] = []
    obj = import_mesh(path, "chair", report=lines.append)
    assert "up=+y" in lines[0] and "units=arbitrary -> scaled x0.05 to a 0.90 m tall chair" in lines[0]
    assert obj.targets.seat_height == pytest.approx(0.45, abs=0.03)
    forced = import_mesh(path, "chair", units="cm", up="+y", report=lines.append)
    assert forced.size[2] == pytest.approx(0.18, abs=0.01)
    assert lines[-1].startswith(f"warning: {path}: implausible size or pose for a chair")
    assert "--units" in lines[-1]


def test_auto_mode_warns_when_even_the_best_guess_is_implausible(tmp_path: Path) -> None:
    """A 0.5 m cube called a chair: no unit or axis gives it a seat, so auto mode still warns."""
    path = write(trimesh.creation.box(extents=[0.5, 0.5, 0.5]), tmp_path / "cube.obj", "+z", 1.0)
    lines: list[str] = []
    obj = import_mesh(path, "chair", report=lines.append)
    assert len(lines) == 2 and lines[0].startswith(f"{path}: up=")
    assert lines[1].startswith(f"warning: {path}: implausible size or pose for a chair: best guess ")
    assert "a chair is 0.75-1.10 m tall" in lines[1] and "--units / --up" in lines[1]
    assert obj.mass > 0  # a warning, not a failure


def test_polygon_soup_with_holes_imports_in_seconds(tmp_path: Path) -> None:
    """Unmerged jittered triangles (every one its own component), 3 % of faces missing, random winding."""
    src = chair().subdivide().subdivide().subdivide()
    rng = np.random.default_rng(0)
    tris = src.triangles[rng.random(len(src.faces)) > 0.03]  # holes: not watertight
    flip = rng.random(len(tris)) < 0.5
    tris[flip] = tris[flip][:, ::-1]
    tris += rng.normal(0.0, 1e-5, tris.shape)  # corners no longer coincide: no vertex merging helps
    assert len(tris) > 4000
    soup = trimesh.Trimesh(
        tris.reshape(-1, 3) * 100.0, np.arange(len(tris) * 3).reshape(-1, 3), process=False
    )
    path = tmp_path / "soup.obj"
    soup.export(path)
    start = time.monotonic()
    obj = import_mesh(path, "chair")
    assert time.monotonic() - start < 20.0
    assert obj.targets.seat_height == pytest.approx(0.45, abs=0.03)
    assert obj.mass > 0


def _write_raw(path: Path, verts: list[list[float]], faces: list[list[int]]) -> Path:
    lines = [f"v {x} {y} {z}" for x, y, z in verts] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("case", "match"),
    [("triangle", "mesh is flat"), ("nan", "non-finite"), ("tiny", "implausible mesh size"),
     ("huge", "implausible mesh size"), ("empty", "no faces")],
)  # fmt: skip
def test_broken_meshes_fail_in_one_line_naming_the_file(case: str, match: str, tmp_path: Path) -> None:
    cube = trimesh.creation.box(extents=[0.5, 0.5, 0.9])
    path = tmp_path / f"{case}.obj"
    if case == "triangle":
        _write_raw(path, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    elif case == "nan":
        verts = cube.vertices.tolist()
        verts[3][1] = math.nan
        _write_raw(path, verts, cube.faces.tolist())
    elif case in ("tiny", "huge"):
        _write_raw(path, (cube.vertices * (1e-9 if case == "tiny" else 1e30)).tolist(), cube.faces.tolist())
    else:
        path.write_text("# nothing\n")
    with pytest.raises(DataError) as err:
        import_mesh(path, "chair")
    msg = str(err.value)
    assert msg.startswith(str(path)) and match in msg and "\n" not in msg


def test_time_budget_stops_with_a_clear_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from physhsi.scene import meshcheck

    monkeypatch.setattr(meshcheck, "IMPORT_BUDGET_S", 0.0)
    monkeypatch.setattr(meshcheck.Budget.__init__, "__defaults__", (0.0,))
    path = write(chair(), tmp_path / "chair.obj", "+z", 1.0)
    with pytest.raises(DataError, match=r"chair\.obj: import exceeded its 0 s CPU budget during loading; "):
        import_mesh(path, "chair")


def test_cli_import_prints_the_choice(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(sofa(), tmp_path / "couch.obj", "+z", 100.0)
    out = tmp_path / "couch"
    assert main(["objects", "import", str(path), "--category", "sofa", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "up=+z" in text and "units=cm" in text and "wrote" in text
    tiny = write(sofa(), tmp_path / "tiny.obj", "+z", 0.1)  # 9 cm tall in "m": warns on stderr
    assert (
        main(["objects", "import", str(tiny), "--category", "sofa", "--units", "m", "--out", str(out)]) == 0
    )
    err = capsys.readouterr().err
    assert err.startswith(f"warning: {tiny}: implausible size or pose for a sofa") and err.count("\n") == 1
    with pytest.raises(SystemExit):
        main(["objects", "import", str(path), "--category", "sofa", "--up", "+w", "--out", str(out)])
    assert "--up" in capsys.readouterr().err

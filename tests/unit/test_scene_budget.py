"""The import's CPU-time budget: a large polygon soup imports within it, every stage is checked, and the
line printed past it names the stage and what to change for that stage."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from physhsi.errors import DataError
from physhsi.scene import meshcheck
from physhsi.scene.importer import import_mesh
from tests.support.meshes import chair, write


def _soup(levels: int) -> trimesh.Trimesh:
    """Returns the test chair subdivided `levels` times as a polygon soup in cm: every triangle has its
    own jittered corners (no vertex merging helps), half of them wound backwards."""
    src = chair()
    for _ in range(levels):
        src = src.subdivide()
    rng = np.random.default_rng(1)
    tris = src.triangles.copy()
    flip = rng.random(len(tris)) < 0.5
    tris[flip] = tris[flip][:, ::-1]
    tris += rng.normal(0.0, 1e-5, tris.shape)
    return trimesh.Trimesh(
        tris.reshape(-1, 3) * 100.0, np.arange(len(tris) * 3).reshape(-1, 3), process=False
    )


@pytest.mark.slow
def test_large_polygon_soup_imports_within_the_budget(tmp_path: Path) -> None:
    """295k faces (the orientation scoring view keeps its cost flat): imports upright in cm, well inside
    the 30 CPU-second budget."""
    soup = _soup(6)
    assert len(soup.faces) > 290_000
    path = tmp_path / "big.stl"
    soup.export(path)
    start = time.process_time()
    obj = import_mesh(path, "chair")
    spent = time.process_time() - start
    assert spent < meshcheck.IMPORT_BUDGET_S, f"{spent:.1f} CPU s"
    assert (dict(obj.params)["up"], dict(obj.params)["units"]) == ("+z", "cm")
    assert obj.targets.seat_height == pytest.approx(0.45, abs=0.03)
    assert obj.size[2] == pytest.approx(0.90, abs=0.02)


@pytest.mark.parametrize("stage", list(meshcheck.STAGE_HINTS))
def test_budget_line_names_the_stage_and_its_hint(stage: str) -> None:
    budget = meshcheck.Budget("sofa.obj", seconds=-1.0)
    with pytest.raises(DataError) as err:
        budget.check(stage)
    msg = str(err.value)
    assert (
        msg == f"sofa.obj: import exceeded its -1 s CPU budget during {stage}; {meshcheck.STAGE_HINTS[stage]}"
    )
    meshcheck.Budget("sofa.obj").check(stage)  # time left: no error


def test_hints_fit_their_stage() -> None:
    assert "--up and --units" in meshcheck.STAGE_HINTS["orientation"]
    assert "decimate" in meshcheck.STAGE_HINTS["loading"]
    assert "--pitch" in meshcheck.STAGE_HINTS["collision decomposition"]
    assert "--pitch" not in meshcheck.STAGE_HINTS["orientation"] + meshcheck.STAGE_HINTS["loading"]


def test_budget_counts_cpu_not_wall_time() -> None:
    budget = meshcheck.Budget("x.obj", seconds=0.05)
    time.sleep(0.2)  # waiting (a busy machine, a slow disk) costs no CPU time
    budget.check("loading")
    assert budget.left() > 0


def test_every_stage_is_checked_in_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    stages: list[str] = []
    original = meshcheck.Budget.check

    def record(self: meshcheck.Budget, stage: str, hint: str | None = None) -> None:
        stages.append(stage)
        original(self, stage, hint)

    monkeypatch.setattr(meshcheck.Budget, "check", record)
    import_mesh(write(chair(), tmp_path / "chair.obj", "+y", 100.0), "chair")
    order = list(dict.fromkeys(stages))
    assert order == ["loading", "orientation", "collision decomposition", "facing", "targets"]
    assert stages.count("orientation") == 7  # before each of the six up axes, and after the choice


def test_expired_budget_stops_after_loading_with_its_hint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(meshcheck.Budget.__init__, "__defaults__", (0.0,))
    path = write(chair(), tmp_path / "chair.obj", "+z", 1.0)
    with pytest.raises(DataError) as err:
        import_mesh(path, "chair")
    msg = str(err.value)
    assert (
        msg
        == f"{path}: import exceeded its 0 s CPU budget during loading; {meshcheck.STAGE_HINTS['loading']}"
    )

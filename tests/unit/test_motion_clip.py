"""Clip format: round trip, validation errors naming file and field, safe pickle, dataset YAML."""

from __future__ import annotations

import os
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.motion.clip import MotionClip, ObjectTrack, load_clip, save_clip
from physhsi.motion.importers.retarget import load_mapping
from physhsi.motion.library import read_dataset
from physhsi.safe_pickle import load_npy


def _clip(rng: np.random.Generator, t: int = 12, obj: bool = True) -> MotionClip:
    track = None
    if obj:
        track = ObjectTrack(
            "chair",
            np.array([0.5, 0.5, 0.9]),
            rng.normal(size=(t, 3)),
            geo.quat_normalize(rng.normal(size=(t, 4))),
            np.array([[0.0, 0.0, 0.42]]),
            ("seat",),
        )
    return MotionClip(
        "c",
        30.0,
        rng.normal(size=(t, 3)),
        geo.quat_normalize(rng.normal(size=(t, 4))),
        rng.normal(size=(t, 28)),
        "test",
        track,
    )


def test_round_trip_keeps_every_field(tmp_path: Path, rng: np.random.Generator) -> None:
    clip = _clip(rng)
    back = load_clip(save_clip(clip, tmp_path / "c.npz"))
    assert back.name == "c" and back.fps == 30.0 and back.source == "test"
    np.testing.assert_array_equal(back.dof_pos, clip.dof_pos)
    np.testing.assert_array_equal(back.root_quat, clip.root_quat)
    assert back.obj is not None and back.obj.category == "chair"
    np.testing.assert_array_equal(back.obj.target("seat"), [0.0, 0.0, 0.42])
    assert load_clip(save_clip(_clip(rng, obj=False), tmp_path / "n.npz")).obj is None


def _write(tmp_path: Path, rng: np.random.Generator, **override: object) -> Path:
    clip = _clip(rng)
    save_clip(clip, tmp_path / "ok.npz")
    with np.load(tmp_path / "ok.npz") as npz:
        data = {k: npz[k] for k in npz.files}
    data.update(override)  # type: ignore[arg-type]
    data = {k: v for k, v in data.items() if v is not None}
    np.savez(tmp_path / "bad.npz", **data)
    return tmp_path / "bad.npz"


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"dof_pos": np.zeros((12, 27))}, "dof_pos"),
        ({"root_pos": np.full((12, 3), np.nan)}, "root_pos"),
        ({"root_quat": np.tile([1.0, 0.2, 0.0, 0.0], (12, 1))}, "root_quat"),
        ({"fps": np.array(0.0)}, "fps"),
        ({"fps": np.array(-5.0)}, "fps"),
        ({"object_quat": None}, "object_quat"),
        ({"object_dims": np.array([0.5, -1.0, 0.2])}, "object_dims"),
        ({"format_version": np.array(7)}, "format_version"),
        ({"dof_pos": None}, "dof_pos"),
    ],
)
def test_invalid_clip_names_file_and_field(
    tmp_path: Path, rng: np.random.Generator, override: dict, field: str
) -> None:
    path = _write(tmp_path, rng, **override)
    with pytest.raises(DataError) as err:
        load_clip(path)
    assert str(path) in str(err.value) and f"'{field}'" in str(err.value)


def test_unknown_joint_in_mapping_is_named(tmp_path: Path) -> None:
    f = tmp_path / "map.yaml"
    f.write_text("pelvis: Hips\nleft_knee: LeftLeg\n")
    with pytest.raises(DataError, match=r"map\.yaml.*unknown joint name 'left_knee'"):
        load_mapping(f)
    g = tmp_path / "map.json"
    g.write_text('{"joint_mapping": {"Hips": "pelvis", "LeftLeg": "left_shin"}}')
    assert load_mapping(g) == {"pelvis": "Hips", "left_shin": "LeftLeg"}


class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.system, (f"touch {self.marker}",))


def test_safe_pickle_refuses_code_execution(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.npy"
    arr = np.empty((), dtype=object)
    arr[()] = {"rotation": _Evil(marker)}
    np.save(evil, arr, allow_pickle=True)
    with pytest.raises(DataError) as err:
        load_npy(evil)
    assert str(evil) in str(err.value) and "system" in str(err.value)
    assert not marker.exists()


def test_safe_pickle_loads_plain_containers(tmp_path: Path) -> None:
    from collections import OrderedDict

    obj = OrderedDict(
        a={"arr": np.arange(6, dtype=np.float32).reshape(2, 3)}, fps=np.int32(60), n=[1, 2.5, "x"]
    )
    np.save(tmp_path / "ok.npy", np.array(obj, dtype=object), allow_pickle=True)
    back = load_npy(tmp_path / "ok.npy")
    assert isinstance(back, OrderedDict) and float(back["fps"]) == 60.0 and back["n"] == [1, 2.5, "x"]
    np.testing.assert_array_equal(back["a"]["arr"], np.arange(6, dtype=np.float32).reshape(2, 3))
    raw = tmp_path / "plain.npy"
    np.save(raw, np.eye(3))
    np.testing.assert_array_equal(load_npy(raw), np.eye(3))
    assert pickle.HIGHEST_PROTOCOL >= 2


def test_dataset_yaml_lists_resolved_files_and_weights(tmp_path: Path, rng: np.random.Generator) -> None:
    save_clip(_clip(rng), tmp_path / "a.npz")
    ok = tmp_path / "ok.yaml"
    ok.write_text("- {file: a.npz, weight: 2}\n")
    assert read_dataset(ok) == [((tmp_path / "a.npz").resolve(), 2.0)]


@pytest.mark.parametrize(
    ("text", "error"),
    [
        pytest.param(
            "motions:\n  - {file: a.npz}\n  - {file: missing.npz}\n",
            r"bad\.yaml: motions\[1\]\.file 'missing\.npz'",
            id="missing-file",
        ),
        pytest.param("- {file: a.npz, weight: -1}\n", r"motions\[0\]\.weight", id="negative-weight"),
    ],
)
def test_dataset_yaml_errors_name_the_entry(
    tmp_path: Path, rng: np.random.Generator, text: str, error: str
) -> None:
    save_clip(_clip(rng), tmp_path / "a.npz")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(DataError, match=error):
        read_dataset(bad)


def test_sliced_clip_keeps_object_in_sync(rng: np.random.Generator) -> None:
    clip = _clip(rng, t=20)
    part = clip.sliced(5, 9)
    assert part.num_frames == 4 and part.obj is not None and part.obj.pos.shape == (4, 3)
    np.testing.assert_array_equal(part.obj.pos, clip.obj.pos[5:9])  # type: ignore[union-attr]
    assert replace(part, fps=2.0).duration == pytest.approx(1.5)

"""The preview store behind /previews: bounded to the newest 10, metadata kept, files in the run dir."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from learner.service.previews import KEEP, MAX_CLIP_BYTES, PreviewStore
from physhsi.errors import ConfigError, DataError
from physhsi.evaluation.preview import PreviewClip, PreviewSpec, encode_webp


def _clip(k: int, data: bytes | None = None) -> PreviewClip:
    return PreviewClip(
        data=data if data is not None else b"RIFF" + bytes([k]) * 100, frames=40, fps=10.0, width=320,
        height=240, episodes=4, successes=k % 5, falls=(k + 1) % 5,
    )  # fmt: skip


class _Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        self.now += 1.5
        return self.now


def test_keeps_the_newest_ten_with_their_metadata(tmp_path: Path) -> None:
    root = tmp_path / "previews"
    store = PreviewStore(root, clock=_Clock())
    for k in range(12):
        meta = store.add(_clip(k), weight_version=100 + k, checkpoint=f"/runs/x/checkpoints/ckpt_{k}.pt")
        assert meta.id == k and meta.bytes == 104
    listed = store.list()
    assert KEEP == 10 and [m["id"] for m in listed] == list(range(11, 1, -1))  # newest first
    newest = listed[0]
    assert newest["weight_version"] == 111 and newest["time"] == pytest.approx(1000.0 + 1.5 * 12)
    assert (newest["successes"], newest["falls"], newest["episodes"]) == (11 % 5, 12 % 5, 4)
    assert newest["checkpoint"] == "ckpt_11.pt"  # the name only: no server paths on the wire
    assert (newest["frames"], newest["fps"], newest["width"], newest["height"]) == (40, 10.0, 320, 240)
    assert newest["media_type"] == "image/webp"
    assert sorted(p.name for p in root.iterdir()) == sorted(
        [f"{k:06d}.webp" for k in range(2, 12)] + [f"{k:06d}.json" for k in range(2, 12)]
    )
    assert store.media(0) is None and store.media(1) is None  # deleted with their files
    assert store.media(11) == (b"RIFF" + bytes([11]) * 100, "image/webp")


def test_a_resumed_run_finds_its_previews_and_continues_numbering(tmp_path: Path) -> None:
    root = tmp_path / "previews"
    first = PreviewStore(root)
    for k in range(3):
        first.add(_clip(k), weight_version=k)
    (root / "000099.json").write_text("{not json")  # a torn file is skipped, not fatal
    (root / "000098.json").write_text(json.dumps({"id": 98}))  # missing fields
    (root / "000004.json").write_text(json.dumps(first.list()[0] | {"id": 4}))  # no clip beside it
    again = PreviewStore(root)
    assert [m["id"] for m in again.list()] == [2, 1, 0]
    assert again.add(_clip(5), weight_version=7).id == 3


def test_reopening_a_fuller_directory_prunes_to_keep(tmp_path: Path) -> None:
    root = tmp_path / "previews"
    big = PreviewStore(root, keep=5)
    for k in range(5):
        big.add(_clip(k), weight_version=k)
    small = PreviewStore(root, keep=2)
    assert [m["id"] for m in small.list()] == [4, 3]
    assert len(list(root.glob("*.webp"))) == 2


def test_the_folder_is_made_by_the_first_add_not_before(tmp_path: Path) -> None:
    from learner.service.server import LearnerService
    from learner.service.sink_learner import SinkCore
    from learner.service.synthetic import mlp_arrays
    from tests.support.service_options import service_options

    core = SinkCore(mlp_arrays(np.random.default_rng(0), 6, (4,), 28), 1 << 30)
    service = LearnerService(core, service_options(6, 8, {"learner.run_dir": str(tmp_path / "run")}))
    root = tmp_path / "run" / "previews"
    assert service.previews.list() == [] and not root.exists()  # a run without --eval-every: no empty folder
    service.previews.add(_clip(0), weight_version=3)
    assert sorted(p.name for p in root.iterdir()) == ["000000.json", "000000.webp"]
    assert [m["id"] for m in PreviewStore(root).list()] == [0]


def test_in_memory_store_is_bounded_too() -> None:
    store = PreviewStore(None, keep=3)
    for k in range(5):
        store.add(_clip(k), weight_version=k)
    assert [m["id"] for m in store.list()] == [4, 3, 2]
    assert store.media(1) is None and store.media(4) is not None


def test_refuses_empty_oversized_or_foreign_clips(tmp_path: Path) -> None:
    store = PreviewStore(tmp_path)
    with pytest.raises(DataError):
        store.add(_clip(0, b""), weight_version=0)
    with pytest.raises(DataError):
        store.add(_clip(0, b"x" * (MAX_CLIP_BYTES + 1)), weight_version=0)
    clip = _clip(0)
    with pytest.raises(DataError):
        store.add(PreviewClip(**{**clip.__dict__, "media_type": "text/html"}), weight_version=0)
    assert store.list() == [] and list(tmp_path.iterdir()) == []


def test_encode_webp_is_an_animation_pillow_reads_back() -> None:
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (24, 32, 3), dtype=np.uint8) for _ in range(5)]
    data = encode_webp(frames, fps=10.0)
    img = Image.open(io.BytesIO(data))
    assert img.format == "WEBP" and img.size == (32, 24) and img.n_frames == 5
    img.seek(1)
    img.load()  # Pillow fills in the frame timing on load
    assert img.info["duration"] == 100  # ms per frame at 10 fps
    with pytest.raises(ValueError):
        encode_webp([], fps=10.0)


def test_preview_spec_bounds() -> None:
    PreviewSpec("sit")
    for bad in ({"episodes": 0}, {"episodes": 17}, {"seconds": 0.0}, {"fps": 60.0}, {"width": 8}):
        with pytest.raises(ConfigError):
            PreviewSpec("sit", **bad)  # type: ignore[arg-type]

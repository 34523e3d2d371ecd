"""The last few policy previews (`physhsi.evaluation.preview`), kept in the run dir and served by /previews.

The periodic evaluation thread adds a clip after each evaluation (in-process, like `tracker.eval_result`);
the status server lists and serves them. Each preview is two files under `run_dir/previews/`:
`NNNNNN.webp` (the clip) and `NNNNNN.json` (its metadata), written atomically (temporary file + rename)
so a reader never sees half a file. Only the newest `keep` (10) are kept: older files are deleted, so a
week-long run does not fill the disk. A resumed run finds the previous previews and continues numbering.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from physhsi.errors import DataError
from physhsi.evaluation.preview import MEDIA_TYPE, PreviewClip

log = logging.getLogger(__name__)
KEEP = 10
MAX_CLIP_BYTES = 8 * 1024 * 1024  # a 4-tile 160x120 clip is ~100 kB; this bounds a misconfigured one
_SUFFIX = {MEDIA_TYPE: ".webp"}


@dataclass(frozen=True)
class PreviewMeta:
    """One stored preview: id (increasing), the checkpoint's weight version, time made (Unix s), the
    shown episodes and how many of them succeeded / fell, frames, frame rate (frames/s), picture size
    (pixels), clip size (bytes), checkpoint file name and media type."""

    id: int
    weight_version: int
    time: float
    episodes: int
    successes: int
    falls: int
    frames: int
    fps: float
    width: int
    height: int
    bytes: int
    checkpoint: str
    media_type: str

    @classmethod
    def from_json(cls, doc: Any) -> PreviewMeta:
        """Returns the metadata in a decoded JSON document; DataError if a field is missing or mistyped."""
        if not isinstance(doc, dict):
            raise DataError("preview metadata: expected a JSON object")
        try:
            meta = cls(**{k: doc[k] for k in cls.__dataclass_fields__})
        except (KeyError, TypeError) as exc:
            raise DataError(f"preview metadata: field {exc} is missing or wrong") from None
        if meta.media_type not in _SUFFIX or not isinstance(meta.id, int) or meta.id < 0:
            raise DataError(f"preview metadata: bad id or media type ({meta.id!r}, {meta.media_type!r})")
        return meta


class PreviewStore:
    """The newest `keep` previews, on disk under `root` (None: in memory only, for a service without a
    run dir); `root` is created by the first `add`, so a run without previews has no empty folder.
    Thread-safe: the eval thread adds while HTTP threads read."""

    def __init__(self, root: Path | None, keep: int = KEEP, clock: Callable[[], float] = time.time) -> None:
        if keep < 1:
            raise ValueError(f"keep: must be >= 1, got {keep}")
        self.root, self.keep, self.clock = root, keep, clock
        self._lock = threading.Lock()
        self._metas: list[PreviewMeta] = []  # oldest first
        self._memory: dict[int, bytes] = {}
        if root is not None and root.is_dir():  # the folder itself is made by the first `add`
            self._metas = self._load()
            self._prune()

    def _load(self) -> list[PreviewMeta]:
        assert self.root is not None
        found = []
        for path in sorted(self.root.glob("*.json")):
            try:
                meta = PreviewMeta.from_json(json.loads(path.read_text()))
            except (OSError, ValueError, DataError) as exc:  # a torn or foreign file: skip, keep going
                log.warning("ignoring preview %s: %s", path, exc)
                continue
            if self._clip_path(meta).is_file():
                found.append(meta)
        return sorted(found, key=lambda m: m.id)

    def _clip_path(self, meta: PreviewMeta) -> Path:
        assert self.root is not None
        return self.root / f"{meta.id:06d}{_SUFFIX[meta.media_type]}"

    def add(self, clip: PreviewClip, weight_version: int, checkpoint: str = "") -> PreviewMeta:
        """Stores `clip` as the newest preview, drops the oldest beyond `keep`; returns its metadata.

        Raises DataError when the clip is empty, too large or of an unknown media type.
        """
        if clip.media_type not in _SUFFIX or not 0 < len(clip.data) <= MAX_CLIP_BYTES:
            raise DataError(f"preview: a {clip.media_type} clip of {len(clip.data)} bytes is not stored")
        with self._lock:
            meta = PreviewMeta(
                id=self._metas[-1].id + 1 if self._metas else 0, weight_version=int(weight_version),
                time=float(self.clock()), episodes=clip.episodes, successes=clip.successes,
                falls=clip.falls, frames=clip.frames, fps=float(clip.fps), width=clip.width,
                height=clip.height, bytes=len(clip.data), checkpoint=Path(checkpoint).name,
                media_type=clip.media_type,
            )  # fmt: skip
            if self.root is None:
                self._memory[meta.id] = clip.data
            else:
                path = self._clip_path(meta)
                path.parent.mkdir(parents=True, exist_ok=True)
                _write_atomic(path, clip.data)  # the clip first: a listed preview always has its clip
                _write_atomic(path.with_suffix(".json"), json.dumps(asdict(meta)).encode())
            self._metas.append(meta)
            self._prune()
        return meta

    def _prune(self) -> None:
        while len(self._metas) > self.keep:
            old = self._metas.pop(0)
            self._memory.pop(old.id, None)
            if self.root is not None:
                path = self._clip_path(old)
                for p in (path.with_suffix(".json"), path):  # metadata first: never a listing without a clip
                    with contextlib.suppress(FileNotFoundError):
                        p.unlink()

    def list(self) -> list[dict[str, Any]]:
        """Returns the stored previews' metadata as dicts, newest first (at most `keep`)."""
        with self._lock:
            return [asdict(m) for m in reversed(self._metas)]

    def media(self, preview_id: int) -> tuple[bytes, str] | None:
        """Returns (clip bytes, media type) of preview `preview_id`, or None when it is not stored."""
        with self._lock:
            meta = next((m for m in self._metas if m.id == preview_id), None)
            if meta is None:
                return None
            if self.root is None:
                return self._memory[meta.id], meta.media_type
            try:
                return self._clip_path(meta).read_bytes(), meta.media_type
            except OSError:  # deleted by hand under a running learner
                return None


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)

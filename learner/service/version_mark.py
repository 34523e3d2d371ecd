"""The weight-version high-water mark: keeps versions monotonic across learner restarts.

A learner that restarts from its last checkpoint would otherwise publish versions it (or its previous
incarnation) already published with different weights: actors holding a newer version would ignore them
(pull-gating only fetches newer versions) and the learner would drop their fragments as from the future.
So every publish records the version in `RUN_DIR/weights_version`, and a resumed learner continues above
the recorded mark.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

MARK_FILE = "weights_version"


def read_mark(run_dir: str | Path) -> int:
    """Returns the highest weight version ever published from `run_dir`, or -1 if none is recorded."""
    path = Path(run_dir) / MARK_FILE
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return -1


def version_after_restart(version: int, run_dir: str | Path) -> int:
    """Returns the version a resumed learner starts at: `version`, lifted above the mark of `run_dir`.

    Applies with or without a checkpoint: a learner killed at v9 before its first checkpoint restarts at
    v10 (not 0), so the actors still on v9 are neither ahead of it nor dropped as stale.
    """
    return max(int(version), read_mark(run_dir) + 1)


class VersionMarkSink:
    """A WeightSink that writes the published version to `run_dir/weights_version` (atomically)."""

    def __init__(self, run_dir: str | Path) -> None:
        self.path = Path(run_dir) / MARK_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.version = read_mark(run_dir)

    def publish(self, version: int, arrays: dict[str, np.ndarray]) -> None:
        """Records `version` when it is above the mark (`arrays` are not stored)."""
        if version <= self.version:
            return
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(f"{version}\n")
        os.replace(tmp, self.path)
        self.version = version

    def close(self) -> None:
        """Nothing to release."""

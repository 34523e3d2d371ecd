"""`physhsi render` writes a real MP4 through offscreen MuJoCo rendering."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np

from launch.cli.main import main


def test_render_random_policy_video(tmp_path: Path) -> None:
    out = tmp_path / "lie.mp4"
    rc = main(
        [
            "render",
            "--task",
            "lie",
            "--random-policy",
            "--out",
            str(out),
            "--seconds",
            "0.5",
            "--width",
            "96",
            "--height",
            "64",
            "--action-std",
            "0.05",
        ]
    )
    assert rc == 0 and out.stat().st_size > 0
    frames = iio.imread(out)
    assert frames.shape == (15, 64, 96, 3)
    assert np.abs(np.diff(frames.astype(float), axis=0)).mean() > 0.0  # the scene moves


def test_render_needs_a_policy_and_a_valid_task(tmp_path: Path) -> None:
    assert main(["render", "--task", "sit", "--out", str(tmp_path / "a.mp4")]) == 2
    assert main(["render", "--task", "dance", "--random-policy", "--out", str(tmp_path / "b.mp4")]) == 2

"""Kinematic playback through MuJoCo's offscreen renderer (MUJOCO_GL=osmesa)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from launch.cli.main import main
from physhsi.motion.clip import save_clip
from physhsi.motion.synth import carry, idle

pytestmark = pytest.mark.skipif(
    os.environ.get("MUJOCO_GL") not in ("osmesa", "egl"), reason="needs MUJOCO_GL"
)


def test_render_video_and_grid(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    box = carry((0.4, 0.3, 0.25))[0].sliced(100, 140)
    still = idle(1.0)[0]
    save_clip(box, tmp_path / "box.npz")
    save_clip(still, tmp_path / "idle.npz")
    video = tmp_path / "box.mp4"
    args = [
        "motions",
        "render",
        str(tmp_path / "box.npz"),
        "--out",
        str(video),
        "--width",
        "96",
        "--height",
        "72",
    ]
    assert main([*args, "--stride", "4"]) == 0
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader])
    assert frames.shape[0] == 10 and frames.shape[1:3] == (72, 96)
    assert frames.std() > 5 and np.abs(frames[0].astype(float) - frames[-1]).mean() > 0.5  # it moves
    grid = tmp_path / "grid.png"
    assert (
        main(
            [
                "motions",
                "render",
                str(tmp_path),
                "--grid",
                "--out",
                str(grid),
                "--width",
                "80",
                "--height",
                "60",
            ]
        )
        == 0
    )
    img = imageio.imread(grid)
    assert img.shape[:2] == (60, 160)
    # the box clip tile shows the orange box: more red than blue pixels in that tile
    left, right = img[:, :80].astype(float), img[:, 80:].astype(float)
    assert (left[..., 0] - left[..., 2]).max() > 60 > (right[..., 0] - right[..., 2]).max()

"""Kinematic playback of clips through MuJoCo's offscreen renderer (set MUJOCO_GL=osmesa headless).

The scene is `physhsi.humanoid.mjcf.scene_xml` plus the clip's object as simple mocap geoms (a box for
boxes and beds, seat + backrest boxes for chairs and sofas), posed every frame from the object track.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion.clip import MotionClip

_RGBA = {"box": "0.8 0.55 0.3 1", "bed": "0.55 0.6 0.8 1", "sofa": "0.5 0.7 0.5 1"}


def object_xml(clip: MotionClip) -> str:
    """Returns a mocap `<body name="clip_object">` with simple geoms for the clip's object ('' if none)."""
    obj = clip.obj
    if obj is None:
        return ""
    x, y, z = (float(v) for v in obj.dims)
    rgba = _RGBA.get(obj.category, "0.7 0.6 0.5 1")
    geoms = []
    if obj.category in ("chair", "sofa") and "seat" in obj.target_names:
        h = float(obj.target("seat")[2])
        back = max(z - h, 0.05)
        geoms.append(f'size="{x / 2} {y / 2} {h / 2}" pos="0 0 {h / 2}"')
        geoms.append(f'size="0.04 {y / 2} {back / 2}" pos="{-x / 2 + 0.04} 0 {h + back / 2}"')
    elif obj.category == "box":  # a box track is its centre
        geoms.append(f'size="{x / 2} {y / 2} {z / 2}"')
    else:  # other tracks are the floor point under the footprint centre
        geoms.append(f'size="{x / 2} {y / 2} {z / 2}" pos="0 0 {z / 2}"')
    body = "".join(f'<geom type="box" {g} rgba="{rgba}" contype="0" conaffinity="0"/>' for g in geoms)
    return f'<body name="clip_object" mocap="true">{body}</body>'


class ClipRenderer:
    """Renders frames [H, W, 3] uint8 of one clip; the camera follows the pelvis from the front-left."""

    def __init__(self, clip: MotionClip, width: int = 640, height: int = 480) -> None:
        import mujoco

        from physhsi.humanoid import mjcf

        self.clip = clip
        self.model = mjcf.compile_model(mjcf.scene_xml(object_xml(clip), num_markers=0))
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 3.5, -15.0, 135.0
        self._mocap = self.model.body("clip_object").mocapid[0] if clip.obj is not None else -1

    def frame(self, i: int) -> np.ndarray:
        """Returns the rendered RGB image [H, W, 3] (uint8) of frame `i`."""
        import mujoco

        c = self.clip
        self.data.qpos[constants.ROOT_QPOS] = np.concatenate([c.root_pos[i], c.root_quat[i]])
        self.data.qpos[constants.DOF_QPOS] = c.dof_pos[i]
        if self._mocap >= 0 and c.obj is not None:
            self.data.mocap_pos[self._mocap] = c.obj.pos[i]
            self.data.mocap_quat[self._mocap] = c.obj.quat[i]
        mujoco.mj_forward(self.model, self.data)
        self.camera.lookat[:] = [c.root_pos[i, 0], c.root_pos[i, 1], 0.8]
        self.renderer.update_scene(self.data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        """Frees the GL context."""
        self.renderer.close()


def render_video(
    clip: MotionClip, out: str | Path, width: int = 640, height: int = 480, stride: int = 1
) -> Path:
    """Writes an mp4 (or gif by suffix) of the clip played at its own fps; returns the path."""
    import imageio.v2 as imageio

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    r = ClipRenderer(clip, width, height)
    try:
        frames: list[Any] = [r.frame(i) for i in range(0, clip.num_frames, max(1, stride))]
    finally:
        r.close()
    fps = clip.fps / max(1, stride)
    if out.suffix == ".gif":
        imageio.mimsave(out, frames, duration=1.0 / fps)
    else:
        imageio.mimsave(out, frames, fps=fps, macro_block_size=1)
    return out


def render_grid(clips: list[MotionClip], out: str | Path, cols: int = 4, width: int = 320, height: int = 240,
                times: tuple[float, ...] = (0.5,)) -> Path:  # fmt: skip
    """Writes a PNG with one tile per (clip, time fraction) side by side, `cols` clips per row."""
    import imageio.v2 as imageio

    if not clips:
        raise DataError("render --grid: no clips given")
    tiles = []
    for clip in clips:
        r = ClipRenderer(clip, width, height)
        try:
            tiles.append(np.concatenate([r.frame(int(f * (clip.num_frames - 1))) for f in times], axis=1))
        finally:
            r.close()
    cols = min(cols, len(tiles))
    blank = np.zeros_like(tiles[0])
    rows = [
        np.concatenate((tiles[i : i + cols] + [blank] * cols)[:cols], axis=1)
        for i in range(0, len(tiles), cols)
    ]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(out, np.concatenate(rows, axis=0))
    return out

"""A cheap live preview of a policy: a few evaluation trials rendered offscreen, tiled, as an animated WebP.

Made by the periodic evaluation (`launch.periodic_eval`) in its own thread, never on the rollout actors,
so it only has to be cheap enough not to starve training: small tiles (160 x 120 px), few frames (10 fps,
a few seconds) and one offscreen renderer per scene model. The scene's marker spheres show the task
target (green: sit / hip / box target, magenta: lie head); a tile's border turns green once its episode
succeeded and red once it failed (fell), as in `physhsi render`.

Animated WebP (Pillow, already a dependency of imageio) rather than MP4: an `<img>` shows it in every
browser without a video codec, and it is small (tens of kB for a 4-tile, 40-frame clip).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from physhsi.errors import ConfigError

if TYPE_CHECKING:  # the status server imports PreviewClip: keep torch and the config out of its imports
    from physhsi.config import Config
    from physhsi.envs.scene_model import SceneTemplate
    from physhsi.models import PolicyState

MEDIA_TYPE = "image/webp"


@dataclass(frozen=True)
class PreviewSpec:
    """What a preview shows: `episodes` trials (evaluation trials 0..episodes-1 of `seed`), `seconds` long,
    sampled at `fps`, each tile `width` x `height` pixels."""

    task: str
    episodes: int = 4
    seconds: float = 4.0
    fps: float = 10.0
    width: int = 160
    height: int = 120
    objects: str = "test"
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.episodes <= 16:
            raise ConfigError(f"preview episodes: expected 1..16, got {self.episodes}")
        if not 0 < self.seconds <= 30 or not 0 < self.fps <= 30:
            raise ConfigError("preview: seconds must be in (0, 30] and fps in (0, 30]")
        if not 16 <= self.width <= 640 or not 16 <= self.height <= 480:
            raise ConfigError("preview: tile width/height must be in 16..640 / 16..480 pixels")


@dataclass(frozen=True)
class PreviewClip:
    """An encoded preview: `data` (animated WebP bytes), its frame count and rate (frames/s), the tiled
    picture size (pixels), and the outcome of the shown episodes within the shown seconds."""

    data: bytes
    frames: int
    fps: float
    width: int
    height: int
    episodes: int
    successes: int
    falls: int
    media_type: str = MEDIA_TYPE


def encode_webp(frames: list[np.ndarray], fps: float, quality: int = 70) -> bytes:
    """Returns the frames (uint8 [H, W, 3], all one size) as a looping animated WebP at `fps` frames/s."""
    from PIL import Image

    if not frames:
        raise ValueError("encode_webp: no frames")
    images = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]
    buf = io.BytesIO()
    duration_ms = max(1, round(1000.0 / fps))
    images[0].save(
        buf, format="WEBP", save_all=True, append_images=images[1:], duration=duration_ms, loop=0,
        quality=quality, method=4,
    )  # fmt: skip
    return buf.getvalue()


def preview_templates(cfg: Config, spec: PreviewSpec) -> list[SceneTemplate]:
    """Returns the compiled scenes of `spec`'s object set (seconds to build: callers keep them)."""
    from physhsi.envs.tasks import get_task
    from physhsi.evaluation import runner

    task = get_task(spec.task)
    ecfg = runner.eval_config(cfg, task.name, spec.seconds)
    return runner.eval_templates(task, ecfg, spec.objects, runner.perturb_config("none"))


def render_preview(
    cfg: Config, state: PolicyState, spec: PreviewSpec, templates: list[SceneTemplate] | None = None
) -> PreviewClip:
    """Plays `spec.episodes` evaluation trials with the policy's mean action and returns the tiled clip.

    Follows the evaluation protocol (default reset, held-out objects) so the preview shows what the
    periodic evaluation scores. `templates` (from `preview_templates`) saves rebuilding the scenes.
    Needs an offscreen GL (MUJOCO_GL=osmesa or egl) in this process.
    """
    from physhsi.envs.render import EnvRenderer, mark_status, status_colors, tile
    from physhsi.envs.tasks import get_task
    from physhsi.envs.vec_env import VecEnv
    from physhsi.evaluation import runner

    task = get_task(spec.task)
    ecfg = runner.eval_config(cfg, task.name, spec.seconds)
    pert = runner.perturb_config("none")
    templates = templates if templates is not None else preview_templates(cfg, spec)
    env = VecEnv(
        task, ecfg, spec.episodes, seed=spec.seed, perturb=pert, templates=templates, auto_reset=False
    )
    obs = runner.reset_trials(env, list(range(spec.episodes)), spec.seed)
    policy = runner.policy_fn(state)
    stride = max(1, round(ecfg.env.control_hz / spec.fps))  # control steps per preview frame
    steps = max(1, round(spec.seconds * ecfg.env.control_hz))
    m = env.num_envs
    succeeded, failed = np.zeros(m, bool), np.zeros(m, bool)
    renderer = EnvRenderer(spec.width, spec.height, cheap=True)
    try:
        n_targets = 2 if task.objects == "lie" else 1  # sit/carry: one target; lie: hip and head
        beacon = lambda i: env.raw.targets[i, :n_targets]  # noqa: E731  world m, for this frame
        last = [renderer.frame(env, i, beacon(i)) for i in range(m)]
        frames = []
        for step in range(steps + 1):
            if step % stride == 0:
                if step:  # a tile freezes on its last frame once its episode failed
                    last = [last[i] if failed[i] else renderer.frame(env, i, beacon(i)) for i in range(m)]
                colors = status_colors(succeeded, failed)
                frames.append(tile([mark_status(f, c) for f, c in zip(last, colors, strict=True)]))
            if step == steps:
                break
            result = env.step(policy(obs))
            succeeded |= runner.success_and_precision(task, env.raw)[0] & ~failed
            failed |= result.terminated & ~succeeded
            obs = result.obs
    finally:
        renderer.close()
    h, w, _ = frames[0].shape
    fps = ecfg.env.control_hz / stride
    return PreviewClip(
        data=encode_webp(frames, fps), frames=len(frames), fps=fps, width=w, height=h,
        episodes=m, successes=int(succeeded.sum()), falls=int(failed.sum()),
    )  # fmt: skip

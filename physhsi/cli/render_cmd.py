"""`physhsi render`: an offscreen tracking-camera video of one episode, with the task targets marked.

The policy is any callable obs [Do] -> action [28]; `--random-policy` uses Gaussian noise around the
standing pose. (A `--checkpoint` option only needs to build such a callable from a saved policy.)
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from physhsi.cli.common import add_config_arguments, config_from_args
from physhsi.errors import ConfigError

HELP = "render an episode of a task to an MP4 video (offscreen MuJoCo, tracking camera)"

Policy = Callable[[np.ndarray], np.ndarray]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --task, --random-policy, --out, --seconds, --width, --height, --seed and config arguments."""
    parser.add_argument("--task", default=None, help="sit | lie | carry | carry_weights (default: task.name)")
    parser.add_argument(
        "--random-policy", action="store_true", help="act with noise around the standing pose"
    )
    parser.add_argument("--action-std", type=float, default=0.2, help="noise std of --random-policy")
    parser.add_argument("--out", required=True, help="output video file (.mp4)")
    parser.add_argument("--seconds", type=float, default=4.0, help="video length in seconds")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--seed", type=int, default=0)
    add_config_arguments(parser)


def random_policy(std: float, seed: int) -> Policy:
    """Returns a policy: standing-pose action + N(0, std^2) noise, clipped to [-1, 1]."""
    from physhsi.humanoid.constants import standing_action

    rng = np.random.default_rng(seed)
    base = standing_action()
    return lambda obs: np.clip(base + std * rng.normal(size=base.shape), -1.0, 1.0)


def render_video(env: object, policy: Policy, frames: int, out: Path, fps: int, seed: int) -> int:
    """Writes `frames` frames of `env` driven by `policy` to `out`; returns the number of episodes."""
    import imageio

    obs, _ = env.reset(seed=seed)  # type: ignore[attr-defined]
    episodes = 1
    with imageio.get_writer(str(out), fps=fps, macro_block_size=1) as writer:
        for _ in range(frames):
            writer.append_data(env.render())  # type: ignore[attr-defined]
            obs, _, term, trunc, _ = env.step(policy(obs))  # type: ignore[attr-defined]
            if term or trunc:
                obs, _ = env.reset()  # type: ignore[attr-defined]
                episodes += 1
    return episodes


def run(args: argparse.Namespace) -> int:
    """Renders the video; returns 0."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")  # headless default; must be set before mujoco renders
    from physhsi.envs import make_env

    if not args.random_policy:
        raise ConfigError("render: choose a policy (--random-policy; checkpoints are not supported yet)")
    if args.seconds <= 0 or args.width < 16 or args.height < 16:
        raise ConfigError("render: --seconds must be > 0 and --width/--height >= 16")
    cfg = config_from_args(args)
    task = args.task or cfg.task.name
    env = make_env(task, cfg, render_mode="rgb_array", width=args.width, height=args.height)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = max(1, round(args.seconds * cfg.env.control_hz))
    episodes = render_video(
        env, random_policy(args.action_std, args.seed), frames, out, cfg.env.control_hz, args.seed
    )
    env.close()
    print(f"wrote {out} ({frames} frames, {episodes} episode(s), task {task})")
    return 0

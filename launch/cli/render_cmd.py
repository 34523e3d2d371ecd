"""`physhsi render`: an offscreen tracking-camera video of policy episodes, with the task targets marked.

The policy is a checkpoint's deterministic mean action (`--checkpoint CKPT`) or Gaussian noise around the
standing pose (`--random-policy`). Episodes follow the evaluation protocol (`physhsi eval`): default reset,
`--objects test|train|DIR`, and episode k is evaluation trial k of `--seed`, so a video shows exactly the
trials that `physhsi eval` scores. `--episodes N` plays them one after another, or side by side with
`--tile`. A tile's border turns green on success and red on failure.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

from launch.cli.common import add_config_arguments, config_from_args
from physhsi.errors import ConfigError

HELP = "render policy episodes of a task to an MP4 video (offscreen MuJoCo, tracking camera)"
MAX_SIZE = (1280, 720)  # the scene's offscreen framebuffer (mjcf <visual><global offwidth/offheight>)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the policy choice, --episodes, --objects, --tile, --out, --seconds, size, seed and config args."""
    parser.add_argument("--task", default=None, help="sit | lie | carry | carry_weights (default: config's)")
    policy = parser.add_mutually_exclusive_group()
    policy.add_argument(
        "--checkpoint", default=None, help="learner checkpoint whose policy acts (mean action)"
    )
    policy.add_argument(
        "--random-policy", action="store_true", help="act with noise around the standing pose"
    )
    parser.add_argument("--action-std", type=float, default=0.2, help="noise std of --random-policy")
    parser.add_argument(
        "--episodes", type=int, default=1, help="number of episodes (evaluation trials 0..N-1)"
    )
    parser.add_argument(
        "--objects", default="test", help="test | train | DIR (from `physhsi objects import`)"
    )
    parser.add_argument(
        "--perturb", default="none", choices=("none", "projectiles", "object_moved"), help="perturbation"
    )
    parser.add_argument("--tile", action="store_true", help="episodes side by side instead of in sequence")
    parser.add_argument("--out", required=True, help="output video file (.mp4)")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each episode in seconds")
    parser.add_argument("--width", type=int, default=640, help="width of one episode's picture (pixels)")
    parser.add_argument("--height", type=int, default=480, help="height of one episode's picture (pixels)")
    parser.add_argument("--seed", type=int, default=0, help="trial seed (as `physhsi eval --seed`)")
    add_config_arguments(parser)


def random_policy(std: float, seed: int) -> Any:
    """Returns a batched policy obs [M, Do] -> standing-pose action + N(0, std^2) noise [M, 28], clipped."""
    from physhsi.humanoid.constants import standing_action

    rng = np.random.default_rng(seed)
    base = standing_action()
    return lambda obs: np.clip(base + std * rng.normal(size=(len(obs), base.size)), -1.0, 1.0)


def _check(args: argparse.Namespace) -> None:
    if not args.random_policy and not args.checkpoint:
        raise ConfigError("render: choose a policy (--checkpoint CKPT or --random-policy)")
    if args.seconds <= 0 or args.episodes < 1:
        raise ConfigError("render: --seconds must be > 0 and --episodes >= 1")
    if not 16 <= args.width <= MAX_SIZE[0] or not 16 <= args.height <= MAX_SIZE[1]:
        raise ConfigError(f"render: --width/--height must be in 16..{MAX_SIZE[0]} / 16..{MAX_SIZE[1]}")


def _policy_and_config(args: argparse.Namespace) -> tuple[Any, Any]:
    """Returns (policy, config) of the chosen policy source."""
    if args.checkpoint:
        from launch.cli.eval_cmd import resolve_config
        from physhsi.evaluation.policy_io import load_policy
        from physhsi.evaluation.runner import policy_fn

        loaded = load_policy(args.checkpoint)
        return policy_fn(loaded.state), resolve_config(args, loaded.cfg)
    return random_policy(args.action_std, args.seed), config_from_args(args)


def run(args: argparse.Namespace) -> int:
    """Renders the video; returns 0."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")  # headless default; must be set before mujoco renders
    import imageio

    from physhsi.envs.render import EnvRenderer, record
    from physhsi.envs.tasks import get_task
    from physhsi.envs.vec_env import VecEnv
    from physhsi.evaluation import runner

    _check(args)
    policy, cfg = _policy_and_config(args)
    task = get_task(args.task or cfg.task.name)
    ecfg = runner.eval_config(cfg, task.name, args.seconds)
    pert = runner.perturb_config(args.perturb)
    templates = runner.eval_templates(task, ecfg, args.objects, pert)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    steps = max(1, round(args.seconds * ecfg.env.control_hz))
    groups = [list(range(args.episodes))] if args.tile else [[k] for k in range(args.episodes)]
    renderer, frames, wins = EnvRenderer(args.width, args.height), 0, 0
    writer: Any
    with imageio.get_writer(str(out), fps=ecfg.env.control_hz, macro_block_size=1) as writer:

        def emit(frame: np.ndarray) -> None:
            nonlocal frames
            writer.append_data(frame)
            frames += 1

        for ids in groups:
            env = VecEnv(
                task, ecfg, len(ids), seed=args.seed, perturb=pert, templates=templates, auto_reset=False
            )
            obs = runner.reset_trials(env, ids, args.seed)
            succeeded, _ = record(
                env,
                policy,
                obs,
                steps,
                renderer,
                emit,
                lambda e: runner.success_and_precision(e.task, e.raw)[0],
            )
            wins += int(succeeded.sum())
    renderer.close()
    print(f"wrote {out} ({frames} frames, {args.episodes} episode(s), {wins} succeeded, task {task.name})")
    return 0

"""`physhsi train`: the whole distributed loop (learner service + Ray rollout actors) on one command."""

from __future__ import annotations

import argparse
import dataclasses
import os

from launch.cli.common import add_config_arguments, add_eval_arguments, config_from_args, parse_duration
from physhsi.config import Config

HELP = "train a task: learner service + Ray rollout actors, live progress, checkpoints in a run directory"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds config, scale, cluster, device, run-dir, resume and duration arguments."""
    add_config_arguments(parser)
    parser.add_argument("--actors", type=int, help="number of rollout actors (default actors.num_actors)")
    parser.add_argument(
        "--envs-per-actor", type=int, help="environments per actor (default actors.envs_per_actor)"
    )
    parser.add_argument("--ray-address", help="join this Ray cluster instead of starting a local one")
    parser.add_argument("--learner", help="attach to a running learner (HOST:PORT) instead of starting one")
    parser.add_argument("--redis-url", help="weights + control state in Redis (cluster mode)")
    parser.add_argument("--device", choices=["cpu", "cuda"], help="learner device")
    parser.add_argument("--run-dir", help="run directory (config, metrics.csv, checkpoints)")
    parser.add_argument(
        "--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint"
    )
    parser.add_argument(
        "--duration", type=parse_duration, help="stop after this long, e.g. 30m (default: Ctrl-C)"
    )
    parser.add_argument("--max-updates", type=int, help="stop after this many learner updates")
    parser.add_argument("--progress-every", type=float, default=5.0, help="seconds between progress lines")
    add_eval_arguments(
        parser, "in this process (with --learner: on the learner, `physhsi learner --eval-every`)"
    )


def resolve(args: argparse.Namespace) -> Config:
    """Returns the run's config: the resumed run's saved config or --config/--set, then the flags."""
    from launch.driver import resume_config

    cfg = resume_config(args.resume, args.overrides) if args.resume else config_from_args(args)
    actors = dataclasses.replace(
        cfg.actors,
        num_actors=args.actors if args.actors is not None else cfg.actors.num_actors,
        envs_per_actor=args.envs_per_actor or cfg.actors.envs_per_actor,
    )
    learner = dataclasses.replace(
        cfg.learner,
        device=args.device or cfg.learner.device,
        run_dir=args.resume or args.run_dir or cfg.learner.run_dir,
    )
    from transport.auth import resolve_token

    service = dataclasses.replace(
        cfg.service,
        redis_url=args.redis_url if args.redis_url is not None else cfg.service.redis_url,
        token=resolve_token(None, cfg.service.token),  # $PHYSHSI_TOKEN, as `physhsi learner`/`actor` read it
    )
    resolved = dataclasses.replace(cfg, actors=actors, learner=learner, service=service)
    from physhsi.config.loader import validate

    validate(resolved, "physhsi train flags")  # --actors -2 or above actors.max_actors is refused here
    return resolved


def run(args: argparse.Namespace) -> int:
    """Trains; prints where the run directory and last checkpoint are; returns 0 (1 if actors failed)."""
    if args.eval_every:  # the preview renders offscreen; must be set before mujoco is first imported
        os.environ.setdefault("MUJOCO_GL", "osmesa")
    from launch.driver import TrainOptions, train

    cfg = resolve(args)
    opts = TrainOptions(
        duration_s=args.duration,
        ray_address=args.ray_address,
        resume=bool(args.resume),
        progress_every_s=args.progress_every,
        max_updates=args.max_updates,
        learner=args.learner,
        eval_every_s=args.eval_every,
        eval_trials=args.eval_trials,
        eval_preview=not args.no_preview,
    )
    result = train(cfg, opts)
    print(f"run directory: {result.run_dir}")
    print(f"last checkpoint: {result.last_checkpoint or 'none (no update finished)'}")
    print(
        f"updates {result.updates}, samples trained {result.samples_trained:,}, weight version {result.weight_version}"
    )
    if result.actor_failures:
        print(f"actors that failed for good: {', '.join(result.actor_failures)}")
        return 1
    return 0

"""`physhsi actor`: one rollout actor process by itself (what a compose actor container runs)."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import signal
import socket
import threading

from launch.cli.common import add_config_arguments, config_from_args

HELP = "run one rollout actor process against a learner (standalone, or as a container's main process)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the learner address, env count, identity, Redis and token arguments."""
    add_config_arguments(parser)
    parser.add_argument("--learner", default="127.0.0.1:50051", help="learner gRPC address HOST:PORT")
    parser.add_argument("--envs", type=int, help="environments in this actor (default actors.envs_per_actor)")
    parser.add_argument("--id", dest="actor_id", help="actor id (default HOSTNAME-PID)")
    parser.add_argument("--redis-url", help="take weights from Redis instead of the gRPC stream")
    parser.add_argument("--token", help="shared token (else $PHYSHSI_TOKEN)")
    parser.add_argument("--max-fragments", type=int, help="stop after sending this many fragments")


def run(args: argparse.Namespace) -> int:
    """Runs the worker until SIGINT/SIGTERM or --max-fragments; prints what it sent; returns 0."""
    from actors.worker import WorkerOptions, run_worker

    logging.basicConfig(level=logging.INFO, format="%(asctime)s actor %(levelname)s %(message)s")
    cfg = config_from_args(args)
    if args.envs:
        cfg = dataclasses.replace(cfg, actors=dataclasses.replace(cfg.actors, envs_per_actor=args.envs))
    opts = WorkerOptions(
        learner=args.learner,
        token=args.token or os.environ.get("PHYSHSI_TOKEN", "") or cfg.service.token,
        redis_url=args.redis_url or "",
        max_fragments=args.max_fragments,
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    actor_id = args.actor_id or f"{socket.gethostname()}-{os.getpid()}"
    print(
        f"actor {actor_id} -> learner {opts.learner} ({cfg.actors.envs_per_actor} envs, task {cfg.task.name})",
        flush=True,
    )
    stats = run_worker(cfg, opts, actor_id, stop)
    print(
        f"actor {actor_id} sent {stats.fragments} fragments, {stats.samples} samples, versions {stats.policy_versions}"
    )
    return 0

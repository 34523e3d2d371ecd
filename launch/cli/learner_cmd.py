"""`physhsi learner`: run the learner service alone (gRPC + HTTP status + training loop).

With `--eval-every` the periodic evaluation (`launch.periodic_eval`) and its dashboard previews run in a
thread of this process, as `physhsi train` runs them for its in-process learner: this is where they go in a
cluster (docker compose, the Ray cluster launcher), since a job driver attached with `--learner` has no
service to report to and the rollout actors never render.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from launch.cli.common import add_config_arguments, add_eval_arguments, config_from_args
from physhsi.config import Config, save_config
from physhsi.errors import ConfigError

if TYPE_CHECKING:
    from launch.periodic_eval import PeriodicEval

HELP = "run the learner service (gRPC fragments/weights, HTTP /status, training loop)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the config, endpoint, Redis, run-dir, token and core arguments."""
    add_config_arguments(parser)
    parser.add_argument("--bind", help="address to bind (default service.bind = 127.0.0.1)")
    parser.add_argument("--grpc-port", type=int, help="gRPC port; 0 picks a free one")
    parser.add_argument("--status-port", type=int, help="HTTP status port; 0 picks a free one, -1 disables")
    parser.add_argument("--redis-url", help="redis://host:port/db: weights + control state in Redis")
    parser.add_argument("--run-dir", help="where checkpoints go (default learner.run_dir)")
    parser.add_argument(
        "--token", help="shared secret (else $PHYSHSI_TOKEN); required for non-loopback binds"
    )
    parser.add_argument("--obs-dim", type=int, help="policy observation size (default from physhsi.envs)")
    parser.add_argument(
        "--amp-dim", type=int, help="discriminator observation size (default from physhsi.envs)"
    )
    parser.add_argument("--core", choices=["learner", "sink"], default="learner",
                        help="'sink' accepts fragments without training (transport tests and benchmarks)")  # fmt: skip
    parser.add_argument(
        "--resume",
        action="store_true",
        help="load the newest checkpoint in the run dir and continue above its weight-version mark",
    )
    add_eval_arguments(parser, "in this process (a thread beside training; the rollout actors never render)")


def _config(args: argparse.Namespace) -> Config:
    """Returns the resolved config with the endpoint/run-dir/token arguments applied."""
    from transport.auth import resolve_token

    cfg = config_from_args(args)
    s = cfg.service
    service = dataclasses.replace(
        s,
        bind=args.bind or s.bind,
        grpc_port=s.grpc_port if args.grpc_port is None else args.grpc_port,
        status_port=s.status_port if args.status_port is None else args.status_port,
        redis_url=s.redis_url if args.redis_url is None else args.redis_url,
        token=resolve_token(args.token, s.token),
    )
    learner = dataclasses.replace(cfg.learner, run_dir=args.run_dir or cfg.learner.run_dir)
    return dataclasses.replace(cfg, service=service, learner=learner)


def _start_eval(args: argparse.Namespace, cfg: Config, service: Any) -> PeriodicEval | None:
    """Starts the periodic evaluation of the run's checkpoints (with `--eval-every`) in this process."""
    if not args.eval_every:
        return None
    from launch.periodic_eval import service_eval

    evaluator = service_eval(service, cfg, args.eval_every, args.eval_trials, preview=not args.no_preview)
    preview = "" if args.no_preview else " and a policy preview"
    print(f"periodic eval every {args.eval_every:g} s: {args.eval_trials} trials{preview}", flush=True)
    return evaluator.start()


def run(args: argparse.Namespace) -> int:
    """Serves until SIGINT/SIGTERM (returns 0) or until the training loop fails (returns 1)."""
    from learner.service.core_factory import build_service

    if args.eval_every and args.core == "sink":
        raise ConfigError("--eval-every: the sink core trains nothing and writes no checkpoints to evaluate")
    if args.eval_every:  # the preview renders offscreen; must be set before mujoco is first imported
        os.environ.setdefault("MUJOCO_GL", "osmesa")
    cfg = _config(args)
    service = build_service(cfg, args.resume, args.core, args.obs_dim, args.amp_dim)
    save_config(cfg, Path(cfg.learner.run_dir) / "config.yaml")  # the resolved config beside the checkpoints
    stop = threading.Event()

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    service.start()
    status = f"{cfg.service.bind}:{service.status_port}" if service.status_port >= 0 else "off"
    print(f"learner listening grpc={service.grpc_address} status={status}", flush=True)
    evaluator = None
    try:
        evaluator = _start_eval(args, cfg, service)
        while not stop.wait(0.5) and service.loop.alive:
            pass
    finally:
        if evaluator is not None:
            evaluator.stop()  # after the evaluation in progress; before the final checkpoint
        service.stop()
    if service.loop.error is not None:
        print(f"physhsi learner: training loop failed: {service.loop.error!r}", file=sys.stderr)
        return 1
    print("learner stopped", flush=True)
    return 0

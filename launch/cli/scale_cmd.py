"""`physhsi scale --actors K`: change the actor count of a running job without restarting it."""

from __future__ import annotations

import argparse
import os

HELP = "change the number of rollout actors of a running training job (live, through the control RPC)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --actors, --learner, --token and --pause/--resume-collection."""
    parser.add_argument("--actors", type=int, help="desired number of rollout actors")
    parser.add_argument("--learner", default="127.0.0.1:50051", help="learner gRPC address HOST:PORT")
    parser.add_argument("--token", help="shared token (else $PHYSHSI_TOKEN)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--pause", action="store_true", help="pause collection on every actor")
    group.add_argument("--unpause", action="store_true", help="resume collection")


def run(args: argparse.Namespace) -> int:
    """Sends the control request and prints the resulting state; returns 0.

    A refused or failed call (wrong token, unreachable learner, count above actors.max_actors) raises
    PhyshsiError, which the CLI prints as one line with exit status 2.
    """
    import grpc

    from physhsi.errors import ConfigError, PhyshsiError
    from transport.client import LearnerClient, rpc_error_line

    if args.actors is None and not args.pause and not args.unpause:
        raise ConfigError("nothing to change: give --actors K, --pause or --unpause")
    if args.actors is not None and args.actors < 0:
        raise ConfigError(f"--actors {args.actors}: must be >= 0")
    paused = True if args.pause else (False if args.unpause else None)
    client = LearnerClient(args.learner, args.token or os.environ.get("PHYSHSI_TOKEN", ""))
    try:
        reply = client.control(desired_actors=args.actors, paused=paused)
    except grpc.RpcError as exc:
        raise PhyshsiError(rpc_error_line(exc, args.learner)) from None
    finally:
        client.close()
    print(f"desired actors {reply.desired_actors}, paused {reply.paused}")
    return 0

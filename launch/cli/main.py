"""Entry point of the `physhsi` command.

Each subcommand lives in its own module under `launch.cli` exposing `HELP` (one line), `add_arguments(parser)`
and `run(args) -> int`. Modules import heavy dependencies (torch, mujoco, ray) inside `run`, so `--help` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence

from physhsi import __version__
from physhsi.errors import PhyshsiError

# name -> module; listed in `physhsi --help` in this order. Issues add their commands here.
COMMANDS: dict[str, str] = {
    "train": "launch.cli.train_cmd",
    "eval": "launch.cli.eval_cmd",
    "render": "launch.cli.render_cmd",
    "view": "launch.cli.view_cmd",
    "status": "launch.cli.status_cmd",
    "scale": "launch.cli.scale_cmd",
    "motions": "launch.cli.motions_cmd",
    "objects": "launch.cli.objects_cmd",
    "learner": "launch.cli.learner_cmd",
    "actor": "launch.cli.actor_cmd",
    "plot": "launch.cli.plot_cmd",
    "export": "launch.cli.export_cmd",
    "config": "launch.cli.config_cmd",
    "doctor": "launch.cli.doctor",
}


def build_parser() -> argparse.ArgumentParser:
    """Returns the top-level parser with every registered subcommand attached."""
    parser = argparse.ArgumentParser(
        prog="physhsi",
        description="Train physically simulated characters to sit, lie down and carry (scene-conditioned AMP).",
    )
    parser.add_argument("--version", action="version", version=f"physhsi {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the CLI and returns the process exit status (0 ok, 1 runtime failure, 2 usage or input error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except PhyshsiError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"physhsi {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"physhsi {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug or an environment failure: one line unless --debug
        if args.debug:
            traceback.print_exc()
        else:
            print(
                f"physhsi {args.command}: error: {type(exc).__name__}: {exc} (rerun with --debug)",
                file=sys.stderr,
            )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

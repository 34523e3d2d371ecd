"""`physhsi config show`: print the resolved configuration as YAML, or every key with its help text."""

from __future__ import annotations

import argparse

from launch.cli.common import add_config_arguments, config_from_args
from physhsi.config import dump_config
from physhsi.config.describe import format_fields

HELP = "show the resolved configuration (defaults + --config file + --set overrides) as YAML"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the `show` action, `--help-fields` and the config arguments."""
    parser.add_argument("action", choices=["show"], help="what to do with the config")
    parser.add_argument(
        "--help-fields",
        action="store_true",
        help="print every config key with its type, resolved value and help text instead of YAML",
    )
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Prints the resolved config YAML (or, with --help-fields, each key's help) to stdout; returns 0."""
    cfg = config_from_args(args)
    print(format_fields(cfg) if args.help_fields else dump_config(cfg), end="")
    return 0

"""`physhsi config show`: print the resolved configuration as YAML."""

from __future__ import annotations

import argparse

from physhsi.cli.common import add_config_arguments, config_from_args
from physhsi.config import dump_config

HELP = "show the resolved configuration (defaults + --config file + --set overrides) as YAML"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the `show` action and the config arguments."""
    parser.add_argument("action", choices=["show"], help="what to do with the config")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Prints the resolved config YAML to stdout; returns 0."""
    print(dump_config(config_from_args(args)), end="")
    return 0

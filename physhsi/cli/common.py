"""Arguments shared by several subcommands."""

from __future__ import annotations

import argparse

from physhsi.config import Config, load_config


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds `--config FILE` and repeated `--set a.b=value` to `parser`."""
    parser.add_argument("--config", metavar="FILE", help="YAML file overriding the defaults (configs/*.yaml)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one field, e.g. --set ppo.learning_rate=1e-4 (repeatable)",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    """Returns the resolved Config named by `--config` and `--set` in `args`."""
    return load_config(args.config, args.overrides)

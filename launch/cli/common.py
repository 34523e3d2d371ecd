"""Arguments shared by several subcommands."""

from __future__ import annotations

import argparse
import re

from physhsi.config import Config, load_config
from physhsi.errors import ConfigError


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


def parse_duration(text: str) -> float:
    """Returns seconds for '90', '90s', '30m', '2h' or '1h30m'; ConfigError otherwise."""
    parts = re.fullmatch(
        r"\s*(?:(\d+(?:\.\d+)?)h)?\s*(?:(\d+(?:\.\d+)?)m)?\s*(?:(\d+(?:\.\d+)?)s?)?\s*", text
    )
    if not text.strip() or parts is None or not any(parts.groups()):
        raise ConfigError(f"duration {text!r}: expected e.g. 90s, 30m, 2h or 1h30m")
    h, m, s = (float(g) if g else 0.0 for g in parts.groups())
    return h * 3600 + m * 60 + s


def add_eval_arguments(parser: argparse.ArgumentParser, where: str) -> None:
    """Adds `--eval-every`, `--eval-trials` and `--no-preview` (the periodic evaluation, run `where`)."""
    parser.add_argument(
        "--eval-every",
        type=parse_duration,
        help=f"evaluate the newest checkpoint this often, e.g. 10m, {where}; the first as soon as one "
        "exists; each also renders a policy preview for the dashboard",
    )
    parser.add_argument("--eval-trials", type=int, default=16, help="trials per periodic evaluation")
    parser.add_argument(
        "--no-preview",
        action="store_true",
        help="no policy preview clip after each periodic evaluation (dashboard 'policy preview')",
    )

"""`physhsi plot RUN_DIR`: training curves of a run as a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = (
    "plot training curves (rewards, discriminator accuracy/logits, samples/s, episode success/fall rate and"
    " length, PPO KL/clip fraction, explained variance, learning rate, action std) of a run directory as a PNG"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds RUN_DIR and --out."""
    parser.add_argument("run_dir", help="a run directory written by `physhsi train` (holds metrics.csv)")
    parser.add_argument("--out", help="PNG path (default RUN_DIR/curves.png)")


def run(args: argparse.Namespace) -> int:
    """Writes the PNG and prints its path; returns 0."""
    from physhsi.evaluation.plot import plot_run

    out = Path(args.out) if args.out else Path(args.run_dir) / "curves.png"
    print(plot_run(args.run_dir, out))
    return 0

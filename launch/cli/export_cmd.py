"""`physhsi export --checkpoint CKPT --out policies/sit.pt`: a small policy-only release checkpoint."""

from __future__ import annotations

import argparse

HELP = "write a policy-only release checkpoint (weights, normalizer, config; no optimizer) for eval/render"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --checkpoint and --out."""
    parser.add_argument("--checkpoint", required=True, help="a full learner checkpoint (ckpt_*.pt)")
    parser.add_argument("--out", required=True, help="release file to write, e.g. policies/sit.pt")


def run(args: argparse.Namespace) -> int:
    """Writes the release file and prints its path and size; returns 0."""
    from physhsi.run.checkpoint_file import export_release

    path = export_release(args.checkpoint, args.out)
    print(f"{path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0

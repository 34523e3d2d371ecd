"""`physhsi eval`: success rate, execution time and precision of a checkpoint by the paper's protocol.

The environment settings come from the checkpoint's stored config (`--config FILE` replaces it,
`--set` overrides either). `--perturb` runs the paper's Table 2 protocol (20 projectiles of 1.2 kg) and
an object-moved variant. Actions are the deterministic policy mean unless `--stochastic`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

from launch.cli.common import add_config_arguments
from physhsi.config import Config, load_config
from physhsi.errors import ConfigError

HELP = "evaluate a checkpoint by the paper's protocol (success rate, time, precision, with CIs)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --checkpoint, --task, --trials, --objects, --perturb, --json, --workers, --seed and more."""
    parser.add_argument("--checkpoint", required=True, help="learner checkpoint file (ckpt_*.pt)")
    parser.add_argument(
        "--task", default=None, help="sit | lie | carry | carry_weights (default: checkpoint's)"
    )
    parser.add_argument("--trials", type=int, default=4096, help="number of trials (paper: 4096)")
    parser.add_argument(
        "--objects", default="test", help="test (held-out set) | train | DIR (from `physhsi objects import`)"
    )
    parser.add_argument(
        "--perturb", action="store_true", help="projectiles (paper Table 2) and object-moved variants"
    )
    parser.add_argument("--json", action="store_true", help="print only the metrics JSON")
    parser.add_argument("--workers", type=int, default=2, help="Ray actors (1 CPU each); 0 = in-process")
    parser.add_argument("--ray-address", default=None, help="join this Ray cluster instead of a local one")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trial draws")
    parser.add_argument("--seconds", type=float, default=20.0, help="time limit per trial (paper: 20 s)")
    parser.add_argument("--batch-size", type=int, default=64, help="trials stepped together per worker")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
    add_config_arguments(parser)


def resolve_config(args: argparse.Namespace, stored: Config) -> Config:
    """Returns the checkpoint's config (or --config's) with --set overrides applied."""
    if args.config:
        return load_config(args.config, args.overrides)
    if not args.overrides:
        return stored
    import tempfile
    from pathlib import Path

    from physhsi.config.loader import dump_config

    # load_config layers --set over a file; the stored config is written to one so the rules stay the same.
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint_config.yaml"
        path.write_text(dump_config(stored))
        return load_config(path, args.overrides)


def _clean(x: Any) -> Any:
    """Returns `x` with NaN floats replaced by None (strict JSON)."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def _run_variant(
    args: argparse.Namespace, cfg: Config, state: Any, task: str, perturb: str
) -> dict[str, Any]:
    from launch.parallel_eval import evaluate_parallel
    from physhsi.evaluation.metrics import summarize
    from physhsi.evaluation.runner import EvalSpec

    spec = EvalSpec(
        task=task,
        objects=args.objects,
        perturb=perturb,
        trials=args.trials,
        seconds=args.seconds,
        seed=args.seed,
        batch_size=args.batch_size,
        deterministic=not args.stochastic,
    )
    t0 = time.monotonic()
    results = evaluate_parallel(spec, cfg, state, args.workers, args.ray_address)
    if not args.json:
        print(f"[{perturb}] {len(results)} trials in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return summarize(results)


def run(args: argparse.Namespace) -> int:
    """Runs the evaluation(s) and prints the JSON or Markdown tables; returns 0."""
    from physhsi.evaluation.metrics import markdown_table
    from physhsi.evaluation.policy_io import load_policy

    if args.workers < 0:
        raise ConfigError(f"eval: --workers must be >= 0, got {args.workers}")
    loaded = load_policy(args.checkpoint)
    cfg = resolve_config(args, loaded.cfg)
    task = args.task or cfg.task.name
    main = _run_variant(args, cfg, loaded.state, task, "projectiles" if args.perturb else "none")
    report: dict[str, Any] = {
        "task": task,
        "objects": args.objects,
        "perturb": "projectiles" if args.perturb else "none",
        "checkpoint": str(args.checkpoint),
        "policy_version": loaded.state.version,
        "seconds": args.seconds,
        "seed": args.seed,
        "deterministic": not args.stochastic,
        **main,
    }
    if args.perturb:
        report["object_moved"] = _run_variant(args, cfg, loaded.state, task, "object_moved")
    if args.json:
        print(json.dumps(_clean(report), indent=2))
        return 0
    print(f"## physhsi eval: {task} on {args.objects} objects ({args.checkpoint}, v{loaded.state.version})\n")
    if args.perturb:
        print("### projectiles: 20 x 1.2 kg at random times (paper Table 2)\n")
    print(markdown_table(task, main, perturbed=args.perturb) + "\n")
    if args.perturb:
        moved = markdown_table(task, report["object_moved"], perturbed=True).splitlines()[:3]
        print("### object moved once mid-trial (no paper number)\n")
        print("\n".join(moved) + "\n")
    return 0

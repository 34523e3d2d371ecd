"""Evaluation throughput: trial-steps/s of `runner.run_batch` for a batch of 1 vs larger batches (one process).

Usage: .venv/bin/python bench/eval_throughput.py [--quick] [--seconds 2] [--trials 32]
A standing-pose policy acts (it stays up for a while, so trials run many steps); the batch-1 run is the
baseline measured in the same process, and the speedup of each batch size is reported against it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from physhsi.config import load_config
from physhsi.envs.tasks import get_task
from physhsi.envs.vec_env import VecEnv
from physhsi.evaluation import runner
from physhsi.humanoid.constants import standing_action


def main() -> None:
    """Prints trial-steps/s for batch sizes 1, 8 and `--trials` on the sit test set."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--trials", type=int, default=32)
    ap.add_argument("--quick", action="store_true", help="1 s trials, 16 of them (what `make bench` runs)")
    args = ap.parse_args()
    if args.quick:
        args.seconds, args.trials = 1.0, 16
    cfg = runner.eval_config(load_config(), "sit", args.seconds)
    task = get_task("sit")
    templates = runner.eval_templates(task, cfg, "test", runner.perturb_config("none"))
    stand = standing_action()
    counted = {"steps": 0}

    def policy(obs: np.ndarray) -> np.ndarray:
        counted["steps"] += len(obs)
        return np.tile(stand, (len(obs), 1))

    base = None
    for batch in (1, 8, args.trials):
        counted["steps"] = 0
        t0 = time.perf_counter()
        for start in range(0, args.trials, batch):
            ids = list(range(start, min(start + batch, args.trials)))
            env = VecEnv(task, cfg, len(ids), seed=0, templates=templates, auto_reset=False)
            runner.run_batch(env, policy, ids, seed=0)
        rate = counted["steps"] / (time.perf_counter() - t0)
        base = base or rate
        print(f"batch {batch:4d}: {rate:8.0f} trial-steps/s  ({rate / base:.2f}x batch 1)")


if __name__ == "__main__":
    main()

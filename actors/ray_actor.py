"""The Ray shell around one rollout worker: one CPU, torch threads 1, restarted by Ray after a crash.

Ray calls `__init__` again when it restarts the process (after SIGKILL, OOM, ...), which draws a new
incarnation id, and re-runs the pending `run` call (`max_task_retries=-1` in the pool). `stop` runs on a
second thread of the actor (`max_concurrency=2`) so it can interrupt `run` between fragments.
"""

from __future__ import annotations

import logging
import os
import threading
from typing import Any

import ray

from actors.worker import WorkerOptions, new_incarnation, run_worker
from physhsi.config import Config


class RolloutActorImpl:
    """Plain-Python body of the Ray actor (kept undecorated so it can be unit-tested without Ray)."""

    def __init__(self, name: str, cfg: Config, opts: WorkerOptions) -> None:
        logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {name} %(levelname)s %(message)s")
        os.environ["OMP_NUM_THREADS"] = str(cfg.actors.torch_threads)
        self.name, self.cfg, self.opts = name, cfg, opts
        self.incarnation = new_incarnation()
        self._stop = threading.Event()

    def run(self) -> dict[str, Any]:
        """Collects and streams fragments until `stop()`; returns a summary of this incarnation's work."""
        stats = run_worker(self.cfg, self.opts, self.name, self._stop, self.incarnation)
        return {"incarnation": self.incarnation, "fragments": stats.fragments, "samples": stats.samples}

    def stop(self) -> bool:
        """Asks `run` to finish after its current fragment; returns True."""
        self._stop.set()
        return True

    def info(self) -> dict[str, Any]:
        """Returns the actor's name, incarnation id and process id."""
        return {"name": self.name, "incarnation": self.incarnation, "pid": os.getpid()}


RolloutActor = ray.remote(num_cpus=1)(RolloutActorImpl)

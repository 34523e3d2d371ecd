"""Periodic evaluation during training: the paper's protocol on a few trials of the newest checkpoint.

Runs in a background thread of the driver, in-process (no Ray), at low cost: `trials` held-out trials every
`every_s` seconds, reported to the learner's status (dashboard `eval` chart) and the run's metrics.csv.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path

from physhsi.config import Config

log = logging.getLogger(__name__)


class PeriodicEval:
    """Evaluates the newest checkpoint of `run_dir` every `every_s` seconds; `report(rate, trials)` gets it."""

    def __init__(
        self,
        cfg: Config,
        every_s: float,
        trials: int,
        report: Callable[[float, int], None],
        seconds: float = 20.0,
    ) -> None:
        self.cfg, self.every_s, self.trials, self.report, self.seconds = cfg, every_s, trials, report, seconds
        self.results: list[tuple[str, float]] = []  # (checkpoint, success rate)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="periodic-eval", daemon=True)

    def start(self) -> PeriodicEval:
        """Starts the background thread; returns self."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stops after the evaluation in progress (if any)."""
        self._stop.set()
        self._thread.join(timeout=120)

    def _newest(self) -> Path | None:
        from learner.checkpoint import list_checkpoints

        found = list_checkpoints(self.cfg.learner.run_dir)
        return found[-1] if found else None

    def evaluate_once(self) -> float | None:
        """Evaluates the newest checkpoint (if it is new); returns its success rate or None."""
        from physhsi.evaluation.metrics import outcome_line, summarize
        from physhsi.evaluation.policy_io import load_policy
        from physhsi.evaluation.runner import EvalSpec, evaluate

        path = self._newest()
        if path is None or (self.results and self.results[-1][0] == str(path)):
            return None
        loaded = load_policy(path)
        spec = EvalSpec(
            task=self.cfg.task.name, trials=self.trials, seconds=self.seconds, batch_size=self.trials
        )
        summary = summarize(evaluate(spec, self.cfg, loaded.state))
        rate = float(summary["success_rate"])
        self.results.append((str(path), rate))
        self.report(rate, self.trials)
        # printed beside the progress lines (logging is not configured for INFO in `physhsi train`)
        print(
            f"[eval] {path.name}: success {rate:.3f} over {self.trials} trials, {outcome_line(summary)}",
            flush=True,
        )
        return rate

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                self.evaluate_once()
            except Exception as exc:  # a bad checkpoint or an eval bug must not stop training
                log.warning("periodic eval failed: %s", exc)

"""Periodic evaluation during training: the paper's protocol on a few trials of the newest checkpoint.

Runs in a background thread of the learner's process (`physhsi train`'s driver, or `physhsi learner`), no
Ray, at low cost: `trials` held-out trials, reported to the learner's status (dashboard `eval` chart) and the
run's metrics.csv. The first evaluation comes as soon as the first checkpoint exists; after that one starts
`every_s` seconds after the previous one started, once a newer checkpoint exists (polled every `poll_s`).
With `preview` set, it then renders a short tiled clip of a few trials (`physhsi.evaluation.preview`) in
this same thread, so the rollout actors never render, and hands it over in-process (the dashboard's
"policy preview", stored by `learner.service.previews`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from physhsi.config import Config

if TYPE_CHECKING:
    from physhsi.evaluation.preview import PreviewClip
    from physhsi.models import PolicyState

log = logging.getLogger(__name__)
PreviewFn = Callable[["PreviewClip", int, str], object]  # (clip, weight version, checkpoint path)
PREVIEW_EPISODES = 4  # 2 x 2 tiles
PREVIEW_SECONDS = 4.0  # of each episode: 40 frames at 10 fps
POLL_S = 2.0  # how often a due evaluation looks for a new checkpoint


class PeriodicEval:
    """Evaluates the newest checkpoint of `run_dir` as soon as there is one, then every `every_s` seconds
    (start to start, when a newer one exists); `report(rate, trials)` gets each result, then
    `preview(clip, weight_version, checkpoint)` a clip of the first `PREVIEW_EPISODES` trials."""

    def __init__(
        self,
        cfg: Config,
        every_s: float,
        trials: int,
        report: Callable[[float, int], None],
        seconds: float = 20.0,
        preview: PreviewFn | None = None,
        preview_seconds: float = PREVIEW_SECONDS,
        poll_s: float = POLL_S,
    ) -> None:
        self.cfg, self.every_s, self.trials, self.report, self.seconds = cfg, every_s, trials, report, seconds
        self.poll_s = min(poll_s, every_s)
        self.preview, self.preview_seconds = preview, min(preview_seconds, seconds)
        self.results: list[tuple[str, float]] = []  # (checkpoint, success rate)
        self.previews = 0  # clips handed to `preview`
        self._templates: list[Any] | None = None  # the preview's compiled scenes, built once per run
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
        from physhsi.run.checkpoint_file import list_checkpoints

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
        if self.preview is not None:
            self._make_preview(loaded.state, path)
        return rate

    def _make_preview(self, state: PolicyState, path: Path) -> None:
        """Renders and hands over the preview of `state`; a failure (no offscreen GL, say) is logged only:
        the evaluation result was already reported."""
        from physhsi.evaluation.preview import PreviewSpec, preview_templates, render_preview

        assert self.preview is not None
        try:
            spec = PreviewSpec(self.cfg.task.name, PREVIEW_EPISODES, self.preview_seconds)
            if self._templates is None:
                self._templates = preview_templates(self.cfg, spec)
            clip = render_preview(self.cfg, state, spec, self._templates)
            self.preview(clip, int(state.version), str(path))
            self.previews += 1
        except Exception as exc:  # e.g. MUJOCO_GL unset on a headless host: training goes on without it
            log.warning("periodic eval: no preview of %s: %s: %s", path.name, type(exc).__name__, exc)

    def _run(self) -> None:
        due = 0.0  # the first evaluation is due at once: it runs as soon as a checkpoint exists
        while not self._stop.wait(self.poll_s):
            if time.monotonic() < due:
                continue
            started = time.monotonic()
            try:
                if self.evaluate_once() is None:  # no new checkpoint yet: look again in poll_s
                    continue
            except Exception as exc:  # a bad checkpoint or an eval bug must not stop training
                log.warning("periodic eval failed: %s", exc)
            due = started + self.every_s  # start to start: the eval's own time counts


def service_eval(
    service: Any, cfg: Config, every_s: float, trials: int, seconds: float = 20.0, preview: bool = True
) -> PeriodicEval:
    """Returns an unstarted PeriodicEval of `service`'s run (a `LearnerService` in this process): results go
    to its status (`tracker.eval_result`), previews (unless `preview` is False) to its `/previews` store."""
    return PeriodicEval(
        cfg, every_s, trials, service.tracker.eval_result, seconds,
        preview=service.previews.add if preview else None,
    )  # fmt: skip

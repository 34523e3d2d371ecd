"""The training thread: the only thread that touches the core (which therefore needs no locking).

It drains accepted fragments into `core.ingest`, runs `core.update()` whenever `core.ready()`, publishes the
new weights, checkpoints every N updates and keeps the Redis mirrors in sync.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from learner.service.control import ControlState
from learner.service.ingest import IngestPipeline
from learner.service.status.tracker import StatusTracker
from physhsi import metric_keys
from physhsi.errors import DataError
from physhsi.fragment import Fragment
from physhsi.interfaces import Core, WeightSink

log = logging.getLogger(__name__)


def core_counters(core: Any) -> dict[str, float]:
    """Returns the core's counters (a dict attribute or a method), {} when it has none."""
    counters = getattr(core, "counters", None)
    if callable(counters):
        counters = counters()
    return {str(k): float(v) for k, v in dict(counters or {}).items()}


Checkpointer = Callable[[], str]  # writes a checkpoint of the core it was built for; returns the path


class TrainingLoop:
    """Runs in its own thread; `error` holds the exception that stopped it, if any."""

    def __init__(
        self,
        core: Core,
        pipeline: IngestPipeline,
        sink: WeightSink,
        tracker: StatusTracker,
        control: ControlState,
        *,
        checkpointer: Checkpointer | None = None,
        checkpoint_every: int = 0,
        maintenance: Callable[[], None] | None = None,
    ) -> None:
        self.core, self.pipeline, self.sink = core, pipeline, sink
        self.tracker, self.control = tracker, control
        self.checkpointer, self.checkpoint_every = checkpointer, checkpoint_every
        self.maintenance = maintenance
        self.error: BaseException | None = None
        self.updates = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="trainer", daemon=True)
        self.lock = threading.Lock()  # held during update/publish so stop() never checkpoints mid-update

    def start(self) -> None:
        """Publishes the initial weights, then starts the thread."""
        self.publish()
        self._thread.start()

    def publish(self) -> None:
        """Publishes the core's current policy state to the sink."""
        state = self.core.policy_state()
        self.sink.publish(int(state.version), state.to_arrays())

    def _ingest(self, frag: Fragment) -> None:
        try:
            ok = self.core.ingest(frag)
        except DataError as exc:  # the service admitted it; a core's assertion still must not kill us
            self.tracker.dropped(frag.actor_id, "rejected", str(exc))
            return
        if not ok:
            self.tracker.core_dropped()

    def step(self, timeout: float = 0.1) -> bool:
        """Ingests at most one fragment, then updates if ready; returns True when an update ran."""
        frag = self.pipeline.get(timeout)
        with self.lock:
            if frag is not None:
                self._ingest(frag)
            if not self.core.ready():
                return False
            metrics = self.core.update()
            self.publish()
            self.updates += 1
            self.tracker.updated(metrics, int(metrics.get(metric_keys.BATCH_SAMPLES, 0)))
            if (
                self.checkpointer is not None
                and self.checkpoint_every > 0
                and self.updates % self.checkpoint_every == 0
            ):
                self.checkpoint()
        return True

    def checkpoint(self) -> str | None:
        """Writes a checkpoint through the checkpointer; returns its path (None without a checkpointer)."""
        if self.checkpointer is None:
            return None
        path = self.checkpointer()
        self.tracker.checkpointed(path, self.updates)
        return path

    def _run(self) -> None:
        last_sync = time.monotonic()
        try:
            while not self._stop.is_set():
                self.step()
                if self.maintenance is not None and time.monotonic() - last_sync > 1.0:
                    self.maintenance()
                    last_sync = time.monotonic()
        except BaseException as exc:  # report, don't vanish: the service turns unhealthy
            log.exception("training loop stopped")
            self.error = exc

    @property
    def alive(self) -> bool:
        """Returns True while the thread runs."""
        return self._thread.is_alive()

    def stop(self, timeout: float = 30.0) -> None:
        """Stops the thread after the current step."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

"""The sink learner: a transport-only learner core that accepts fragments and re-versions fixed weights,
without training.

It implements the same duck-typed interface as `learner.learner.Learner` (ingest / ready / update /
policy_state / counters dict), so the service, the transport benchmark and the service tests can run the whole
gRPC/Redis path with the learning cost removed. `physhsi learner --core sink` serves it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from physhsi import metric_keys
from physhsi.fragment import Fragment


@dataclass(frozen=True)
class SinkPolicyState:
    """Fixed arrays tagged with a version (the subset of `physhsi.models.PolicyState` the service uses)."""

    version: int
    arrays: dict[str, np.ndarray]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Returns name -> array, including 'version' as an int64 scalar (like PolicyState.to_arrays)."""
        return {**self.arrays, "version": np.asarray(self.version, dtype=np.int64)}


class SinkCore:
    """Counts ingested samples; `update()` once `batch_samples` arrived (tests keep fragments with a subclass,
    tests/support/recording_core.py)."""

    def __init__(self, arrays: dict[str, np.ndarray], batch_samples: int) -> None:
        self._arrays = dict(arrays)
        self._batch_samples = int(batch_samples)
        self._lock = threading.Lock()
        self.version = 0
        self.pending_samples = 0
        self.counters: dict[str, int] = dict.fromkeys(metric_keys.COUNTERS, 0)

    def ingest(self, fragment: Fragment) -> bool:
        """Returns True: the fragment's samples count towards the next update (admission is the service's)."""
        with self._lock:
            self.pending_samples += fragment.num_samples
            self.counters[metric_keys.FRAGMENTS_RECEIVED] += 1
            self.counters[metric_keys.SAMPLES_RECEIVED] += fragment.num_samples
        return True

    def ready(self) -> bool:
        """Returns True when at least `batch_samples` samples are pending."""
        with self._lock:
            return self.pending_samples >= self._batch_samples

    def update(self) -> dict[str, float]:
        """Consumes the pending samples, bumps the version and returns batch_samples and version (no losses)."""
        with self._lock:
            trained = self.pending_samples
            self.counters[metric_keys.SAMPLES_TRAINED] += trained
            self.counters[metric_keys.UPDATES] += 1
            self.pending_samples = 0
            self.version += 1
        return {metric_keys.BATCH_SAMPLES: float(trained), metric_keys.VERSION: float(self.version)}

    def policy_state(self) -> SinkPolicyState:
        """Returns the fixed arrays tagged with the current version."""
        return SinkPolicyState(self.version, self._arrays)

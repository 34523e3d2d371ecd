"""Fragment admission: rate limit, decode + validate, registration, dedupe, staleness, bounded queue.

`IngestPipeline.submit` runs on gRPC stream threads; the training loop drains `get()`. The queue is the
learner's backpressure point: while it is full `submit` blocks, the ack is withheld, and the actor's
client stops at its credit of K unacknowledged fragments.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from learner.service.codec import decode_fragment
from learner.service.control import ControlState
from learner.service.stats import StatusTracker
from physhsi.errors import DataError
from physhsi.fragment import Fragment
from protos.physhsi.v1 import fragment_pb2, learner_pb2

SEEN_WINDOW = 4096  # seqs remembered per (actor, incarnation); older ones count as duplicates


class RateLimited(Exception):
    """An actor exceeded its fragments-per-second budget."""


@dataclass(frozen=True)
class IngestLimits:
    """What a fragment must satisfy: dims, staleness, size and per-actor rate."""

    obs_dim: int
    amp_dim: int
    action_dim: int = 28
    max_policy_lag: int = 4
    max_fragment_samples: int = 1 << 20
    fragments_per_second: float = 50.0


class TokenBucket:
    """Allows `rate` events/s on average with bursts up to `capacity`."""

    def __init__(self, rate: float, capacity: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.rate, self.capacity, self._clock = rate, capacity, clock
        self.tokens, self._t = capacity, clock()

    def take(self) -> bool:
        """Returns True and spends a token if one is available."""
        now = self._clock()
        self.tokens = min(self.capacity, self.tokens + (now - self._t) * self.rate)
        self._t = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class SeqWindow:
    """The seqs seen for one (actor, incarnation), bounded to the newest SEEN_WINDOW."""

    def __init__(self) -> None:
        self.seen: set[int] = set()
        self.order: deque[int] = deque()
        self.max_seq = -1

    def reserve(self, seq: int) -> bool:
        """Returns False if `seq` was seen (or is too old to tell); else records it and returns True."""
        if seq in self.seen or seq <= self.max_seq - SEEN_WINDOW:
            return False
        self.seen.add(seq)
        self.order.append(seq)
        self.max_seq = max(self.max_seq, seq)
        while len(self.order) > SEEN_WINDOW:
            self.seen.discard(self.order.popleft())
        return True

    def release(self, seq: int) -> None:
        """Forgets `seq` (its enqueue was abandoned), so a resend is accepted."""
        self.seen.discard(seq)


class IngestPipeline:
    """Admits fragments into a bounded queue; thread-safe."""

    def __init__(
        self,
        limits: IngestLimits,
        control: ControlState,
        tracker: StatusTracker,
        weight_version: Callable[[], int],
        queue_size: int,
    ) -> None:
        self.limits = limits
        self.control = control
        self.tracker = tracker
        self.weight_version = weight_version
        self.queue: queue.Queue[Fragment] = queue.Queue(maxsize=max(1, queue_size))
        self._lock = threading.Lock()
        self._seen: dict[tuple[str, str], SeqWindow] = {}
        self._buckets: dict[str, TokenBucket] = {}
        self._closed = threading.Event()

    def _rate_ok(self, actor_id: str) -> bool:
        rate = self.limits.fragments_per_second
        if rate <= 0:
            return True
        with self._lock:
            bucket = self._buckets.setdefault(actor_id, TokenBucket(rate, max(2.0, rate)))
            return bucket.take()

    def _decode(self, msg: fragment_pb2.TrajectoryFragment) -> Fragment:
        lim = self.limits
        t, m = [*msg.actions.shape, 0, 0][:2]
        if t * m > lim.max_fragment_samples:
            raise DataError(
                f"fragment field 'actions': {t}x{m} samples exceed the limit {lim.max_fragment_samples}"
            )
        frag = decode_fragment(msg, lim.obs_dim, lim.amp_dim, lim.action_dim)
        rec = self.control.get(frag.actor_id)
        if rec is None:
            raise DataError(
                f"fragment field 'actor_id': actor {frag.actor_id!r} is not registered (call Register)"
            )
        if rec.incarnation != frag.incarnation:
            raise DataError(
                f"fragment field 'incarnation': {frag.incarnation!r} is not the registered incarnation of "
                f"actor {frag.actor_id!r}"
            )
        return frag

    def submit(self, msg: fragment_pb2.TrajectoryFragment, still_active: Callable[[], bool]) -> int | None:
        """Returns the AckResult for `msg`, or None if the caller went away while the queue was full.

        Raises RateLimited, or DataError naming the bad field (the fragment is then counted as rejected).
        """
        actor = msg.actor_id or "<unknown>"
        self.tracker.received(int(np.prod(list(msg.actions.shape)[:2])) if len(msg.actions.shape) >= 2 else 0)
        if not self._rate_ok(actor):
            self.tracker.dropped(actor, "rate_limited")
            raise RateLimited(f"actor {actor!r} exceeds {self.limits.fragments_per_second} fragments/s")
        try:
            frag = self._decode(msg)
        except DataError as exc:
            self.tracker.dropped(actor, "rejected", str(exc))
            raise
        self.control.touch(frag.actor_id)
        key = (frag.actor_id, frag.incarnation)
        with self._lock:
            fresh = self._seen.setdefault(key, SeqWindow()).reserve(frag.seq)
        if not fresh:
            self.tracker.dropped(frag.actor_id, "duplicate")
            return learner_pb2.ACK_RESULT_DUPLICATE
        lag = self.weight_version() - frag.policy_version
        if lag > self.limits.max_policy_lag or lag < 0:  # < 0: collected by a policy this learner never had
            self.tracker.dropped(frag.actor_id, "stale")
            return learner_pb2.ACK_RESULT_STALE
        if not self._put(frag, still_active):
            with self._lock:
                self._seen[key].release(frag.seq)
            return None
        self.tracker.accepted(
            frag.actor_id, frag.num_samples, frag.policy_version, float(frag.task_rewards.mean()),
            frag.episode_returns, frag.episode_successes,
        )  # fmt: skip
        return learner_pb2.ACK_RESULT_ACCEPTED

    def _put(self, frag: Fragment, still_active: Callable[[], bool]) -> bool:
        while not self._closed.is_set():
            try:
                self.queue.put(frag, timeout=0.1)
                return True
            except queue.Full:
                if not still_active():
                    return False
        return False

    def get(self, timeout: float) -> Fragment | None:
        """Returns the next accepted fragment, or None after `timeout` seconds."""
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        """Stops blocking submitters (their fragments are not acknowledged and will be resent)."""
        self._closed.set()

"""Fragment admission: registration, rate limit, decode + validate, dedupe, staleness, bounded queue.

This is the one place that decides which fragments train: the learner core trusts what `get()` hands it
(it only asserts the shapes it needs). Staleness is judged at `submit` and once more as the trainer takes a
fragment from the queue (`get`), since the learner may have updated while it waited; both are the same
rule (`IngestLimits.lag_ok`).

Input is untrusted: nothing is created per actor id (rate bucket, seq window, stats row) before the id is
known to be registered, and the per-actor state is dropped again when the registration expires (`forget`).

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
from dataclasses import dataclass, field
from functools import cached_property

from learner.service.control import ActorRecord, ControlState
from learner.service.status.tracker import StatusTracker
from physhsi.config import PPOConfig, ServiceConfig
from physhsi.errors import DataError
from physhsi.fragment import Fragment, ValueBounds
from physhsi.humanoid.constants import NUM_DOFS
from protos.physhsi.v1 import fragment_pb2, learner_pb2
from transport.codec import decode_fragment
from transport.ids import check_id

SEEN_WINDOW = ServiceConfig().seq_window  # default seq window: seqs remembered per (actor, incarnation)
MAX_SEQ = (1 << 53) - 1  # ~3e6 years at 100 fragments/s; also exact as a float in JSON consumers
MAX_FRAGMENT_SAMPLES = 1 << 20  # T x M of one fragment; far above any horizon x envs an actor runs


class NotRegistered(DataError):
    """A fragment from an actor id with no live registration (never registered, or expired): the client
    re-registers and resends (gRPC FAILED_PRECONDITION), so an actor paused past the expiry loses nothing."""


class RateLimited(Exception):
    """An actor exceeded its fragments-per-second budget."""


@dataclass(frozen=True)
class FragmentDims:
    """The array sizes a fragment must have: policy obs, discriminator obs and action (per env and step)."""

    obs: int
    amp: int
    action: int = NUM_DOFS


@dataclass(frozen=True)
class IngestLimits:
    """What a fragment must satisfy, read from the config sections that declare each limit: dims, value
    bounds, rate and seq window (`service`), staleness (`ppo.max_policy_lag`)."""

    dims: FragmentDims
    service: ServiceConfig = field(default_factory=ServiceConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    max_fragment_samples: int = MAX_FRAGMENT_SAMPLES

    @cached_property
    def bounds(self) -> ValueBounds:
        """Returns the largest |value| per fragment field (`service.max_abs_*`)."""
        return ValueBounds.from_service(self.service)

    @property
    def fragments_per_second(self) -> float:
        """Returns the per-actor rate limit (0 = unlimited)."""
        return self.service.max_fragments_per_second_per_actor

    def lag_ok(self, learner_version: int, policy_version: int) -> bool:
        """Returns True when a fragment of `policy_version` may train at `learner_version`: at most
        `ppo.max_policy_lag` versions behind, and not ahead (a policy this learner never had)."""
        return 0 <= learner_version - policy_version <= self.ppo.max_policy_lag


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
    """The seqs seen for one (actor, incarnation), bounded to the newest `window`.

    A seq may lead the newest one seen by at most `window`, and the first one must be below
    `first + window`, where `first` is the seq the actor registered with (`RegisterRequest.next_seq`, 0 for
    a fresh incarnation): one far-future seq (2^64-1, or 2^53-1 as the very first fragment) would otherwise
    turn every later fragment of the incarnation into a "too old" duplicate.
    """

    def __init__(self, window: int = SEEN_WINDOW, first: int = 0) -> None:
        self.window = max(1, int(window))
        self.first = max(0, int(first))
        self.seen: set[int] = set()
        self.order: deque[int] = deque()
        self.max_seq = self.first - 1  # as if the seq before the expected first one had been seen

    def _check_lead(self, seq: int) -> None:
        """Raises DataError naming 'seq' when `seq` exceeds MAX_SEQ or leads the window too far."""
        if seq > MAX_SEQ:
            raise DataError(f"fragment field 'seq': {seq} exceeds the largest accepted seq {MAX_SEQ}")
        if seq <= self.max_seq + self.window:
            return
        if self.max_seq < self.first:  # nothing at or past the registered start yet
            raise DataError(
                f"fragment field 'seq': the first seq {seq} of this incarnation is not below "
                f"{self.first} (the registered next_seq) + service.seq_window={self.window}"
            )
        raise DataError(
            f"fragment field 'seq': {seq} leads the newest seq {self.max_seq} of this incarnation by more "
            f"than service.seq_window={self.window}"
        )

    def reserve(self, seq: int) -> bool:
        """Returns False if `seq` was seen (or is too old to tell); else records it and returns True.

        Raises DataError naming 'seq' when it exceeds MAX_SEQ, leads the newest seen seq by more than
        `window`, or is a first seq at or past `first + window` (nothing is recorded then).
        """
        self._check_lead(seq)
        if seq in self.seen or seq <= self.max_seq - self.window:
            return False
        self.seen.add(seq)
        self.order.append(seq)
        self.max_seq = max(self.max_seq, seq)
        while len(self.order) > self.window:
            self.seen.discard(self.order.popleft())
        return True

    def release(self, seq: int) -> None:
        """Forgets `seq` (its enqueue was abandoned), so a resend is accepted."""
        self.seen.discard(seq)


class IngestPipeline:
    """Admits fragments into a queue of `service.ingest_queue_fragments`; thread-safe."""

    def __init__(
        self,
        limits: IngestLimits,
        control: ControlState,
        tracker: StatusTracker,
        weight_version: Callable[[], int],
    ) -> None:
        self.limits = limits
        self.control = control
        self.tracker = tracker
        self.weight_version = weight_version
        size = max(1, limits.service.ingest_queue_fragments)
        self.queue: queue.Queue[Fragment] = queue.Queue(maxsize=size)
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

    def _registered_actor(self, msg: fragment_pb2.TrajectoryFragment) -> ActorRecord:
        """Returns the registration of `msg`'s actor when it is a valid id registered with this incarnation.

        Raises DataError naming 'actor_id' / 'incarnation'; an invalid or unregistered id is counted in
        the service totals only, so rejected input creates no per-id state.
        """
        try:
            check_id("fragment field 'actor_id'", msg.actor_id)
            rec = self.control.get(msg.actor_id)
            if rec is None:
                raise NotRegistered(
                    f"fragment field 'actor_id': actor {msg.actor_id!r} is not registered (call Register)"
                )
        except DataError as exc:
            self.tracker.dropped(None, "rejected", str(exc))
            raise
        if rec.incarnation != msg.incarnation:
            error = DataError(
                f"fragment field 'incarnation': {msg.incarnation[:64]!r} is not the registered incarnation "
                f"of actor {msg.actor_id!r}"
            )
            self.tracker.dropped(msg.actor_id, "rejected", str(error))
            raise error
        return rec

    def _decode(self, msg: fragment_pb2.TrajectoryFragment) -> Fragment:
        lim = self.limits
        t, m = [*msg.actions.shape, 0, 0][:2]
        if t * m > lim.max_fragment_samples:
            raise DataError(
                f"fragment field 'actions': {t}x{m} samples exceed the limit {lim.max_fragment_samples}"
            )
        return decode_fragment(msg, lim.dims.obs, lim.dims.amp, lim.dims.action, lim.bounds)

    def _reserve(self, frag: Fragment, first: int) -> bool:
        """Returns True when `frag.seq` is new for its incarnation; raises DataError outside the window.

        `first` (the registered next_seq) anchors the window of an incarnation not seen before.
        """
        key = (frag.actor_id, frag.incarnation)
        with self._lock:
            window = self._seen.get(key)
            if window is not None:
                return window.reserve(frag.seq)
            window = SeqWindow(self.limits.service.seq_window, first)
            fresh = window.reserve(frag.seq)  # a refused first seq leaves no window behind
            self._seen[key] = window
            return fresh

    def submit(self, msg: fragment_pb2.TrajectoryFragment, still_active: Callable[[], bool]) -> int | None:
        """Returns the AckResult for `msg`, or None if the caller went away while the queue was full.

        Raises RateLimited, or DataError naming the bad field (the fragment is then counted as rejected).
        """
        self.tracker.received()
        rec = self._registered_actor(msg)
        actor = rec.actor_id
        if not self._rate_ok(actor):
            self.tracker.dropped(actor, "rate_limited")
            raise RateLimited(f"actor {actor!r} exceeds {self.limits.fragments_per_second} fragments/s")
        try:
            frag = self._decode(msg)
            fresh = self._reserve(frag, rec.next_seq)
        except DataError as exc:
            self.tracker.dropped(actor, "rejected", str(exc))
            raise
        self.tracker.validated(frag.num_samples)  # after every check that can reject it
        self.control.touch(frag.actor_id)
        key = (frag.actor_id, frag.incarnation)
        if not fresh:
            self.tracker.dropped(frag.actor_id, "duplicate")
            return learner_pb2.ACK_RESULT_DUPLICATE
        if not self.limits.lag_ok(self.weight_version(), frag.policy_version):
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

    def forget(self, actor_id: str, keep_incarnation: str | None = None) -> None:
        """Drops the rate bucket (unless an incarnation is kept) and the seq windows of `actor_id`.

        With `keep_incarnation` only the windows of the actor's other (older) incarnations go.
        """
        with self._lock:
            if keep_incarnation is None:
                self._buckets.pop(actor_id, None)
            for key in [k for k in self._seen if k[0] == actor_id and k[1] != keep_incarnation]:
                del self._seen[key]

    def state_sizes(self) -> dict[str, int]:
        """Returns the number of rate buckets and seq windows held (tests bound memory with it)."""
        with self._lock:
            return {"buckets": len(self._buckets), "seq_windows": len(self._seen)}

    def get(self, timeout: float) -> Fragment | None:
        """Returns the next accepted fragment, or None after `timeout` seconds.

        A fragment that fell more than `ppo.max_policy_lag` behind while it waited (the learner updated
        meanwhile) is dropped here and counted as `core_dropped` (accepted, then not trained); None then.
        """
        try:
            frag = self.queue.get(timeout=timeout)
        except queue.Empty:
            return None
        if not self.limits.lag_ok(self.weight_version(), frag.policy_version):
            self.tracker.core_dropped()
            return None
        return frag

    def close(self) -> None:
        """Stops blocking submitters (their fragments are not acknowledged and will be resent)."""
        self._closed.set()

"""The learner's gRPC concurrency budget: long-lived streams never take the threads of short calls.

The sync gRPC server runs every call on a pool thread for as long as the call lasts, so a stream
(StreamFragments, SubscribeWeights, Health.Watch) holds a thread for hours while Register, Heartbeat,
Control, GetStatus and Health.Check hold one for milliseconds. With one shared ceiling, ~32 actors with 2
streams each took all 64 threads and every short call failed with RESOURCE_EXHAUSTED. Here streams are
counted against their own limit, derived from `actors.max_actors`, and the pool is that limit plus
`service.grpc_workers` threads reserved for short calls, which streams can therefore never reach.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TypeVar

import grpc

STREAMS_PER_ACTOR = 2  # StreamFragments + SubscribeWeights (Redis-weights actors use only the first)
SPARE_STREAMS = 8  # Health.Watch probes and an actor's old stream lingering while it reconnects
T = TypeVar("T")


@dataclass(frozen=True)
class ConcurrencyLimits:
    """Stream limit and thread counts of the gRPC server (all counts of calls/threads)."""

    max_streams: int
    control_workers: int

    @classmethod
    def for_actors(cls, max_actors: int, control_workers: int) -> ConcurrencyLimits:
        """Returns the limits for up to `max_actors` actors plus `control_workers` short-call threads."""
        return cls(STREAMS_PER_ACTOR * max(int(max_actors), 1) + SPARE_STREAMS, max(int(control_workers), 1))

    @property
    def threads(self) -> int:
        """Returns the server's thread-pool size (= its maximum of concurrent calls)."""
        return self.max_streams + self.control_workers


class StreamBudget:
    """Counts open long-lived streams; `guard` refuses a stream beyond `limit` with RESOURCE_EXHAUSTED."""

    def __init__(self, limit: int, hint: str = "raise actors.max_actors") -> None:
        self.limit = int(limit)
        self.hint = hint
        self._lock = threading.Lock()
        self._open = 0
        self.refused = 0  # streams turned away since start

    @property
    def open(self) -> int:
        """Returns the number of streams open now."""
        with self._lock:
            return self._open

    @property
    def saturated(self) -> bool:
        """Returns True when no further stream would be accepted."""
        return self.open >= self.limit

    def _acquire(self) -> bool:
        with self._lock:
            if self._open >= self.limit:
                self.refused += 1
                return False
            self._open += 1
            return True

    def _releaser(self) -> Callable[[], None]:
        done = threading.Event()

        def release() -> None:
            if done.is_set():
                return
            done.set()
            with self._lock:
                self._open -= 1

        return release

    def guard(self, context: grpc.ServicerContext, stream: Callable[[], Iterator[T]]) -> Iterator[T]:
        """Yields from `stream()` while holding one slot; aborts with RESOURCE_EXHAUSTED when none is free.

        The slot is released when the generator ends or is closed, or when gRPC ends the call (cancel,
        deadline, disconnect), whichever comes first.
        """
        if not self._acquire():
            context.abort(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"learner stream limit reached ({self.limit} long-lived streams open; {self.hint})",
            )
        release = self._releaser()
        context.add_callback(release)
        try:
            yield from stream()
        finally:
            release()

    def describe(self) -> dict[str, int | bool]:
        """Returns {open, limit, refused, saturated} for the status document."""
        with self._lock:
            opened, refused = self._open, self.refused
        return {"open": opened, "limit": self.limit, "refused": refused, "saturated": opened >= self.limit}

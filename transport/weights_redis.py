"""The Redis weight backend: blob + version written in one MULTI/EXEC, PUBLISH as a wake-up hint only.

Keys (prefix = cfg.service.redis_prefix): `{prefix}:weights:blob` (serialized WeightsUpdate, which carries
its own version, so a reader can never pair a blob with the wrong version), `{prefix}:weights:version`
(cheap to poll) and the channel `{prefix}:weights:hint`. Subscribers poll the version key as well as
listening for hints, because pub/sub silently drops messages while a subscriber is disconnected.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable

import numpy as np
import redis

from physhsi.config.loader import is_redacted
from physhsi.errors import ConfigError
from physhsi.interfaces import WeightsSnapshot
from transport.codec import decode_weights_bytes, encode_weights

# The Redis failures that mean 'the store is unreachable right now' (retried, reported), not a bug.
REDIS_ERRORS = (redis.ConnectionError, redis.TimeoutError)

log = logging.getLogger(__name__)


def redis_client(url: str, timeout: float = 2.0) -> redis.Redis:
    """Returns a client for `url` with bounded socket timeouts (outages fail fast instead of hanging).

    Raises ConfigError for a URL whose password was redacted when a config was saved (`redact_url`).
    """
    if is_redacted(url):
        raise ConfigError(
            "service.redis_url: its password was redacted when the config was saved; "
            "pass the real URL (physhsi train/learner --redis-url)"
        )
    return redis.Redis.from_url(url, socket_timeout=timeout, socket_connect_timeout=timeout)


class RedisWeightSink:
    """Learner side: stores each snapshot atomically; a failed write is retried on the next publish/flush."""

    def __init__(self, client: redis.Redis, prefix: str) -> None:
        self.client = client
        self.blob_key = f"{prefix}:weights:blob"
        self.version_key = f"{prefix}:weights:version"
        self.channel = f"{prefix}:weights:hint"
        self._lock = threading.Lock()
        self._pending: tuple[int, bytes] | None = None
        self.published = 0
        self.failures = 0

    def publish(self, version: int, arrays: dict[str, np.ndarray]) -> None:
        """Writes (blob, version) in one transaction then PUBLISHes the version; never raises on outages."""
        blob = encode_weights(version, arrays).SerializeToString()
        with self._lock:
            self._pending = (int(version), blob)
        self.flush()

    def flush(self) -> bool:
        """Retries the last unwritten snapshot; returns True when Redis holds the newest one."""
        with self._lock:
            pending = self._pending
            if pending is None:
                return True
            version, blob = pending
            try:
                pipe = self.client.pipeline(transaction=True)
                pipe.set(self.blob_key, blob)
                pipe.set(self.version_key, version)
                pipe.execute()
                self.client.publish(self.channel, str(version))
            except REDIS_ERRORS as exc:
                self.failures += 1
                log.warning("redis weight publish v%d failed (will retry): %s", version, exc)
                return False
            self._pending = None
            self.published += 1
            return True

    def ensure_present(self, version: int, current: Callable[[], tuple[int, dict[str, np.ndarray]]]) -> None:
        """Republishes `current()` when Redis lost the weights (restart without persistence) or is behind
        `version`; `current` is only called when needed (building the arrays costs a weight copy)."""
        try:
            raw = self.client.get(self.version_key)
        except REDIS_ERRORS:
            return
        if raw is None or int(raw) < version:  # type: ignore[arg-type]
            self.publish(*current())

    def close(self) -> None:
        """Closes the connection pool."""
        self.client.close()


class RedisWeightSource:
    """Actor side: `poll` checks the version key, fetches the blob only when newer, waits on hints."""

    def __init__(self, client: redis.Redis, prefix: str, poll_interval: float = 0.5) -> None:
        self.client = client
        self.blob_key = f"{prefix}:weights:blob"
        self.version_key = f"{prefix}:weights:version"
        self.channel = f"{prefix}:weights:hint"
        self.poll_interval = float(poll_interval)
        self._pubsub: redis.client.PubSub | None = None
        self.fetches = 0  # blob downloads: stays equal to versions actually used (pull-gated)

    def _newer(self, have_version: int) -> WeightsSnapshot | None:
        raw = self.client.get(self.version_key)
        if raw is None or int(raw) <= have_version:  # type: ignore[arg-type]
            return None
        blob = self.client.get(self.blob_key)
        if blob is None:
            return None
        version, arrays = decode_weights_bytes(bytes(blob))  # type: ignore[arg-type]
        self.fetches += 1
        return WeightsSnapshot(version, arrays) if version > have_version else None

    def _wait_hint(self, seconds: float) -> None:
        if self._pubsub is None:
            self._pubsub = self.client.pubsub(ignore_subscribe_messages=True)
            self._pubsub.subscribe(self.channel)
        self._pubsub.get_message(timeout=seconds)

    def poll(self, have_version: int, timeout: float = 0.0) -> WeightsSnapshot | None:
        """Returns the stored snapshot if newer than `have_version`, waiting up to `timeout` s; None otherwise.

        Redis outages are ridden out until the deadline (reconnecting), never raised.
        """
        deadline = time.monotonic() + timeout
        while True:
            try:
                snap = self._newer(have_version)
                if snap is not None:
                    return snap
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._wait_hint(min(left, self.poll_interval))
            except REDIS_ERRORS as exc:
                log.debug("redis weight poll failed: %s", exc)
                self._reset_pubsub()
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                time.sleep(min(left, self.poll_interval))

    def _reset_pubsub(self) -> None:
        if self._pubsub is not None:
            with contextlib.suppress(*REDIS_ERRORS):
                self._pubsub.close()
            self._pubsub = None

    def close(self) -> None:
        """Closes the subscription and the connection pool."""
        self._reset_pubsub()
        self.client.close()

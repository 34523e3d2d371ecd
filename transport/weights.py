"""Versioned, pull-gated weight broadcast: one interface, two backends (learner gRPC stream, Redis).

A sink publishes (version, named arrays); a source's `poll(have_version, timeout)` returns a snapshot only
when a newer version exists, so an actor never downloads weights it already has. The gRPC backend is the
embedded default (`WeightHub` on the learner + `GrpcWeightSource` on the actor); the Redis backend is in
`transport.weights_redis`. The payload is always a serialized `physhsi.v1.WeightsUpdate`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence

import grpc
import numpy as np

from physhsi.interfaces import WeightSink, WeightsSnapshot
from protos.physhsi.v1 import learner_pb2, learner_pb2_grpc
from transport.codec import decode_weights, encode_weights

log = logging.getLogger(__name__)


class WeightHub:
    """The learner's in-process latest snapshot, encoded once and shared by every gRPC subscriber."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._msg: learner_pb2.WeightsUpdate | None = None
        self._closed = False

    @property
    def closed(self) -> bool:
        """Returns True after `close()`."""
        return self._closed

    @property
    def version(self) -> int:
        """Returns the newest published version, -1 before the first publish."""
        with self._cond:
            return -1 if self._msg is None else int(self._msg.version)

    def publish(self, version: int, arrays: dict[str, np.ndarray]) -> None:
        """Encodes and stores the snapshot, then wakes every waiting subscriber."""
        msg = encode_weights(version, arrays)
        with self._cond:
            self._msg = msg
            self._cond.notify_all()

    def wait_newer(self, have_version: int, timeout: float) -> learner_pb2.WeightsUpdate | None:
        """Returns the stored message if its version > `have_version` (waiting up to `timeout` s), else None."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._closed and (self._msg is None or self._msg.version <= have_version):
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return None if self._closed else self._msg

    def poll(self, have_version: int, timeout: float = 0.0) -> WeightsSnapshot | None:
        """Returns the newest snapshot when newer than `have_version` (in-process WeightSource)."""
        msg = self.wait_newer(have_version, timeout)
        return None if msg is None else WeightsSnapshot(*decode_weights(msg))

    def close(self) -> None:
        """Releases every waiting subscriber."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()


class MultiSink:
    """Publishes to several sinks in order (e.g. the local hub and Redis)."""

    def __init__(self, sinks: Sequence[WeightSink]) -> None:
        self.sinks = list(sinks)

    def publish(self, version: int, arrays: dict[str, np.ndarray]) -> None:
        """Publishes to every sink."""
        for sink in self.sinks:
            sink.publish(version, arrays)

    def close(self) -> None:
        """Closes every sink."""
        for sink in self.sinks:
            sink.close()


class GrpcWeightSource:
    """Actor side of the gRPC backend: a background SubscribeWeights stream keeping the newest snapshot.

    The learner pushes only versions newer than the one this source last received; after a dropped
    connection the stream is reopened (with backoff) from that version.
    """

    def __init__(
        self,
        channel: grpc.Channel,
        actor_id: str = "",
        metadata: Sequence[tuple[str, str]] = (),
        have_version: int = -1,
    ) -> None:
        self._stub = learner_pb2_grpc.LearnerStub(channel)
        self._actor_id = actor_id
        self._metadata = tuple(metadata)
        self._cond = threading.Condition()
        self._latest: WeightsSnapshot | None = None
        self._have = int(have_version)
        self._stop = threading.Event()
        self._call: grpc.Future | None = None
        self.error: grpc.RpcError | None = None  # set when the learner refuses us (e.g. UNAUTHENTICATED)
        self.received = 0
        self._thread = threading.Thread(target=self._run, name="weights-grpc", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        backoff = 0.05
        while not self._stop.is_set():
            req = learner_pb2.WeightsRequest(actor_id=self._actor_id, have_version=self._have)
            try:
                call = self._stub.SubscribeWeights(req, metadata=self._metadata)
                self._call = call  # type: ignore[assignment]
                if self._stop.is_set():  # close() ran before the call existed
                    call.cancel()
                for msg in call:
                    self._store(msg)
                    backoff = 0.05
            except grpc.RpcError as exc:
                code = exc.code() if hasattr(exc, "code") else None
                if code in (grpc.StatusCode.UNAUTHENTICATED, grpc.StatusCode.PERMISSION_DENIED):
                    self.error = exc
                    with self._cond:
                        self._cond.notify_all()
                    return
            self._stop.wait(backoff)
            backoff = min(backoff * 2, 2.0)

    def _store(self, msg: learner_pb2.WeightsUpdate) -> None:
        version, arrays = decode_weights(msg)
        with self._cond:
            if version > self._have:
                self._have = version
                self._latest = WeightsSnapshot(version, arrays)
                self.received += 1
                self._cond.notify_all()

    def poll(self, have_version: int, timeout: float = 0.0) -> WeightsSnapshot | None:
        """Returns the newest received snapshot if newer than `have_version` (waits up to `timeout` s)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._latest is None or self._latest.version <= have_version:
                if self.error is not None:
                    raise self.error
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._cond.wait(left)
            return self._latest

    def close(self) -> None:
        """Stops the background stream."""
        self._stop.set()
        if self._call is not None:
            self._call.cancel()
        self._thread.join(timeout=5.0)

"""Actor-side client of the learner: unary calls, weight subscription and the credit-enforcing fragment stream.

`FragmentStream.send` never lets more than K = credit fragments be unacknowledged; it blocks (or times out)
instead, which is how learner backpressure reaches the rollout loop. Unacknowledged fragments are resent
after a reconnect (the learner ignores the duplicates), so a dropped connection or a learner restart loses
nothing that the learner had not already accepted.

Seqs keep counting across reconnects, learner restarts and expired registrations; every (re)connect first
registers again with `next_seq` = the oldest unacknowledged seq (else the next new one), which is where the
learner anchors the seq window of an incarnation it has not seen yet. A failed Register opens no stream
(the connect is retried), so no fragment reaches a learner that does not know where the actor stands.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections import Counter, OrderedDict
from collections.abc import Callable, Iterator
from typing import Any

import grpc

from physhsi.errors import DataError, PhyshsiError
from physhsi.fragment import Fragment
from protos.physhsi.v1 import fragment_pb2, health_pb2, health_pb2_grpc, learner_pb2, learner_pb2_grpc
from transport.auth import bearer_metadata
from transport.codec import encode_fragment
from transport.weights import GrpcWeightSource

log = logging.getLogger(__name__)
FATAL_CODES = {
    grpc.StatusCode.INVALID_ARGUMENT,
    grpc.StatusCode.UNAUTHENTICATED,
    grpc.StatusCode.PERMISSION_DENIED,
    grpc.StatusCode.UNIMPLEMENTED,
}
RETRY_LIMITED_CODES = {grpc.StatusCode.RESOURCE_EXHAUSTED, grpc.StatusCode.FAILED_PRECONDITION}
MAX_EXHAUSTED_RETRIES = 8


class LearnerRejected(PhyshsiError):
    """The learner refused the stream for a reason a retry cannot fix; `code` is the gRPC status code."""

    def __init__(self, code: grpc.StatusCode, details: str) -> None:
        super().__init__(f"learner rejected the fragment stream ({code.name}): {details}")
        self.code = code
        self.details = details


def rpc_error_line(exc: grpc.RpcError, target: str) -> str:
    """Returns one line describing a failed call to the learner at `target` (status code + details)."""
    code = exc.code() if hasattr(exc, "code") else grpc.StatusCode.UNKNOWN
    details = exc.details() if hasattr(exc, "details") else str(exc)
    details = " ".join(str(details or "").split())  # gRPC details may span lines
    if code == grpc.StatusCode.UNAUTHENTICATED:
        hint = " (check --token / $PHYSHSI_TOKEN)"
    elif code in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED):
        hint = " (is the learner running at that address?)"
    else:
        hint = ""
    return f"learner {target}: {code.name}: {details}{hint}"


def make_channel(target: str, max_message_bytes: int = 16 * 1024 * 1024) -> grpc.Channel:
    """Returns an insecure channel to `target` ('host:port') with matching message-size limits."""
    return grpc.insecure_channel(
        target,
        options=[
            ("grpc.max_receive_message_length", max_message_bytes),
            ("grpc.max_send_message_length", max_message_bytes),
        ],
    )


class FragmentStream:
    """One long-lived StreamFragments call with at most `max_unacked` fragments in flight."""

    def __init__(
        self,
        stub: learner_pb2_grpc.LearnerStub,
        metadata: tuple[tuple[str, str], ...],
        max_unacked: int,
        on_connect: Callable[[int], None] | None = None,
        max_message_bytes: int = 16 * 1024 * 1024,
    ) -> None:
        self._stub, self._metadata = stub, metadata
        self.max_message_bytes = int(max_message_bytes)
        self.max_unacked = max(1, int(max_unacked))
        self._on_connect = on_connect
        self._cond = threading.Condition()
        self._pending: OrderedDict[tuple[str, int], fragment_pb2.TrajectoryFragment] = OrderedDict()
        self._outbox: queue.Queue[fragment_pb2.TrajectoryFragment | None] = queue.Queue()
        self._credit = self.max_unacked
        self._next_seq = 0  # one past the highest seq sent
        self._closing = False
        self._call: Any = None
        self.error: LearnerRejected | None = None
        self.results: Counter[str] = Counter()  # AckResult name -> count
        self.learner_version = -1
        self.max_in_flight = 0  # the most unacknowledged fragments ever observed (<= credit)
        self.reconnects = 0
        self._thread = threading.Thread(target=self._run, name="fragment-stream", daemon=True)
        self._thread.start()

    @property
    def unacked(self) -> int:
        """Returns the number of sent, not yet acknowledged fragments."""
        with self._cond:
            return len(self._pending)

    def resume_seq(self) -> int:
        """Returns the lowest seq this stream may still send: its oldest unacknowledged one, else the next new one."""
        with self._cond:
            return min((seq for _, seq in self._pending), default=self._next_seq)

    def send(
        self, fragment: Fragment | fragment_pb2.TrajectoryFragment, timeout: float | None = None
    ) -> None:
        """Queues `fragment` for sending; blocks while `credit` fragments are unacknowledged.

        Raises TimeoutError after `timeout` seconds without credit, LearnerRejected after a fatal error,
        DataError when the encoded fragment exceeds the message size limit.
        """
        msg = encode_fragment(fragment) if isinstance(fragment, Fragment) else fragment
        size = msg.ByteSize()
        if size > self.max_message_bytes:
            raise DataError(
                f"fragment seq {msg.seq}: {size} bytes exceed service.max_message_bytes={self.max_message_bytes}"
                " (send shorter fragments: lower ppo.horizon or envs per actor)"
            )
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self.error is None and len(self._pending) >= min(self.max_unacked, self._credit):
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise TimeoutError(
                        f"no credit from the learner for {timeout} s ({len(self._pending)} unacked)"
                    )
                self._cond.wait(left)
            if self.error is not None:
                raise self.error
            self._pending[(msg.incarnation, msg.seq)] = msg
            self._next_seq = max(self._next_seq, msg.seq + 1)
            self.max_in_flight = max(self.max_in_flight, len(self._pending))
            self._outbox.put(msg)

    def flush(self, timeout: float | None = None) -> bool:
        """Waits until every sent fragment is acknowledged; returns False on timeout. Raises LearnerRejected."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._pending and self.error is None:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._cond.wait(left)
            if self.error is not None:
                raise self.error
        return True

    def _requests(self, outbox: queue.Queue) -> Iterator[fragment_pb2.TrajectoryFragment]:
        while True:
            msg = outbox.get()
            if msg is None:
                return
            yield msg

    def _connect(self) -> Any:
        if self._on_connect is not None:  # a failed Register raises: no stream without a registration
            self._on_connect(self.resume_seq())
        with self._cond:
            self._outbox.put(None)  # ends the previous call's request iterator
            self._outbox = queue.Queue()
            for msg in self._pending.values():  # resend in order; the learner drops what it already has
                self._outbox.put(msg)
            outbox = self._outbox
        return self._stub.StreamFragments(self._requests(outbox), metadata=self._metadata)

    def _on_ack(self, ack: learner_pb2.FragmentAck) -> None:
        with self._cond:
            self._pending.pop((ack.incarnation, ack.seq), None)
            self.results[learner_pb2.AckResult.Name(ack.result)] += 1
            self.learner_version = int(ack.learner_version)
            if ack.credit > 0:
                self._credit = int(ack.credit)
            self._cond.notify_all()

    def _run(self) -> None:
        backoff, retried = 0.05, 0
        while True:
            try:
                self._call = self._connect()
                if self._closing:
                    self._call.cancel()
                for ack in self._call:
                    self._on_ack(ack)
                    backoff, retried = 0.05, 0
            except grpc.RpcError as exc:
                code = exc.code() if hasattr(exc, "code") else grpc.StatusCode.UNKNOWN
                retried += int(code in RETRY_LIMITED_CODES)
                # RESOURCE_EXHAUSTED is the rate limit and FAILED_PRECONDITION an expired registration that
                # the reconnect hook renews: both retried, unless they repeat with no progress at all
                unfixable = code == grpc.StatusCode.FAILED_PRECONDITION and self._on_connect is None
                fatal = code in FATAL_CODES or unfixable or retried > MAX_EXHAUSTED_RETRIES
                if fatal and not self._closing:
                    with self._cond:
                        self.error = LearnerRejected(
                            code, exc.details() if hasattr(exc, "details") else str(exc)
                        )
                        self._cond.notify_all()
                    return
            if self._closing:
                return
            time.sleep(backoff)  # the learner is away or throttling us: reconnect and resend
            backoff = min(backoff * 2, 2.0)
            self.reconnects += 1

    def close(self) -> None:
        """Ends the stream (pending fragments are abandoned)."""
        self._closing = True
        with self._cond:
            self._outbox.put(None)
            self._cond.notify_all()
        if self._call is not None:
            self._call.cancel()
        self._thread.join(timeout=5.0)


class LearnerClient:
    """Thin typed wrapper around the Learner and Health stubs, with the bearer token attached."""

    def __init__(self, target: str, token: str = "", max_message_bytes: int = 16 * 1024 * 1024) -> None:
        self.target = target
        self.max_message_bytes = max_message_bytes
        self.channel = make_channel(target, max_message_bytes)
        self.metadata = bearer_metadata(token)
        self.stub = learner_pb2_grpc.LearnerStub(self.channel)
        self._health = health_pb2_grpc.HealthStub(self.channel)

    def register(
        self, actor_id: str, host: str, num_envs: int, incarnation: str, next_seq: int = 0
    ) -> learner_pb2.RegisterReply:
        """Returns the learner's RegisterReply (schema version, dims, credit K, control flags).

        `next_seq` is the lowest fragment seq the actor sends from now on (0 for a fresh incarnation).
        """
        req = learner_pb2.RegisterRequest(
            actor_id=actor_id, host=host, num_envs=num_envs, incarnation=incarnation, next_seq=next_seq
        )
        return self.stub.Register(req, metadata=self.metadata, timeout=10.0)

    def heartbeat(self, actor_id: str, incarnation: str, policy_version: int) -> learner_pb2.HeartbeatReply:
        """Returns the HeartbeatReply (known, paused, desired_actors, weight_version)."""
        req = learner_pb2.HeartbeatRequest(
            actor_id=actor_id, incarnation=incarnation, policy_version=policy_version
        )
        return self.stub.Heartbeat(req, metadata=self.metadata, timeout=10.0)

    def control(
        self, desired_actors: int | None = None, paused: bool | None = None
    ) -> learner_pb2.ControlReply:
        """Sets the given control values; returns the resulting (desired_actors, paused)."""
        req = learner_pb2.ControlRequest()
        if desired_actors is not None:
            req.desired_actors = desired_actors
        if paused is not None:
            req.paused = paused
        return self.stub.Control(req, metadata=self.metadata, timeout=10.0)

    def status(self) -> dict[str, Any]:
        """Returns the status document (docs/status-schema.md)."""
        reply = self.stub.GetStatus(learner_pb2.StatusRequest(), metadata=self.metadata, timeout=10.0)
        return json.loads(reply.json)

    def health(self, service: str = "") -> int:
        """Returns the grpc.health.v1 ServingStatus of `service` ('' = the server)."""
        reply = self._health.Check(health_pb2.HealthCheckRequest(service=service), timeout=10.0)
        return int(reply.status)

    def weights(self, actor_id: str = "", have_version: int = -1) -> GrpcWeightSource:
        """Returns a WeightSource fed by a SubscribeWeights stream."""
        return GrpcWeightSource(self.channel, actor_id, self.metadata, have_version)

    def fragment_stream(
        self, max_unacked: int, register: tuple[str, str, int, str] | None = None
    ) -> FragmentStream:
        """Returns a FragmentStream; with `register` = (actor_id, host, envs, incarnation) it re-registers on
        every (re)connect, with the stream's `resume_seq()` as next_seq, so a restarted learner learns about
        the actor (and where its seqs stand) before its fragments arrive."""
        hook = None
        if register is not None:
            hook = lambda next_seq: self._reregister(register, next_seq)  # noqa: E731
        return FragmentStream(self.stub, self.metadata, max_unacked, hook, self.max_message_bytes)

    def _reregister(self, info: tuple[str, str, int, str], next_seq: int) -> None:
        try:
            self.register(*info, next_seq=next_seq)
        except grpc.RpcError as exc:  # re-raised: the stream retries the connect (or gives up if fatal)
            log.debug("re-register failed: %s", exc)
            raise

    def close(self) -> None:
        """Closes the channel."""
        self.channel.close()

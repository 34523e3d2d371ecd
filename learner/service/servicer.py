"""The physhsi.v1.Learner gRPC servicer: moves messages between the wire and the ingest/control/weights parts.

It holds no training logic. Status codes: INVALID_ARGUMENT for a bad fragment (message names the field),
RESOURCE_EXHAUSTED when an actor exceeds its rate limit or too many actors are registered,
FAILED_PRECONDITION for a fragment of an unregistered (e.g. expired) actor: the client re-registers and resends,
UNAUTHENTICATED from `auth.TokenInterceptor`. Identifiers follow `transport.ids`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import grpc

from learner.service.control import ControlState, TooManyActors
from learner.service.ingest import MAX_SEQ, FragmentDims, IngestPipeline, NotRegistered, RateLimited
from learner.service.limits import StreamBudget
from physhsi.config import ActorsConfig
from physhsi.errors import ConfigError, DataError
from protos.physhsi.v1 import fragment_pb2, learner_pb2, learner_pb2_grpc
from transport.codec import FRAGMENT_SCHEMA_VERSION
from transport.ids import check_id
from transport.weights import WeightHub


@dataclass(frozen=True)
class ServicerSettings:
    """Values the servicer advertises to actors: the fragment dims and the credit K
    (`actors.max_unacked_fragments`)."""

    dims: FragmentDims
    actors: ActorsConfig = field(default_factory=ActorsConfig)

    @property
    def max_unacked(self) -> int:
        """Returns the credit K: fragments an actor may have unacknowledged."""
        return self.actors.max_unacked_fragments


class LearnerServicer(learner_pb2_grpc.LearnerServicer):
    """Implements every RPC of physhsi.v1.Learner on top of the service parts."""

    def __init__(
        self,
        settings: ServicerSettings,
        pipeline: IngestPipeline,
        control: ControlState,
        hub: WeightHub,
        status: Callable[[], dict[str, Any]],
        streams: StreamBudget | None = None,
    ) -> None:
        self.settings = settings
        self.streams = streams or StreamBudget(1 << 30)
        self.pipeline = pipeline
        self.control = control
        self.hub = hub
        self.status = status

    def StreamFragments(  # gRPC method name
        self, request_iterator: Iterator[fragment_pb2.TrajectoryFragment], context: grpc.ServicerContext
    ) -> Iterator[learner_pb2.FragmentAck]:
        """Yields one ack per fragment, in order; aborts the stream on a bad fragment or rate excess.

        RESOURCE_EXHAUSTED also when the stream budget (`limits.StreamBudget`) is used up.
        """
        return self.streams.guard(context, lambda: self._fragments(request_iterator, context))

    def _fragments(
        self, request_iterator: Iterator[fragment_pb2.TrajectoryFragment], context: grpc.ServicerContext
    ) -> Iterator[learner_pb2.FragmentAck]:
        for msg in request_iterator:
            try:
                result = self.pipeline.submit(msg, context.is_active)
            except RateLimited as exc:
                context.abort(grpc.StatusCode.RESOURCE_EXHAUSTED, str(exc))
            except NotRegistered as exc:  # retryable: the client re-registers on reconnect and resends
                context.abort(grpc.StatusCode.FAILED_PRECONDITION, str(exc))
            except DataError as exc:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(exc))
            if result is None:
                return
            yield learner_pb2.FragmentAck(
                actor_id=msg.actor_id,
                incarnation=msg.incarnation,
                seq=msg.seq,
                result=result,  # type: ignore[arg-type]
                credit=self.settings.max_unacked,
                learner_version=self.hub.version,
            )

    def SubscribeWeights(  # gRPC method name
        self, request: learner_pb2.WeightsRequest, context: grpc.ServicerContext
    ) -> Iterator[learner_pb2.WeightsUpdate]:
        """Yields the newest weights each time their version exceeds what this subscriber already has.

        RESOURCE_EXHAUSTED when the stream budget is used up.
        """
        return self.streams.guard(context, lambda: self._weights(request, context))

    def _weights(
        self, request: learner_pb2.WeightsRequest, context: grpc.ServicerContext
    ) -> Iterator[learner_pb2.WeightsUpdate]:
        have = int(request.have_version)
        while context.is_active():
            msg = self.hub.wait_newer(have, timeout=0.5)
            if msg is None:
                if self.hub.closed:
                    return
                continue
            have = int(msg.version)
            yield msg

    def Register(  # gRPC method name
        self, request: learner_pb2.RegisterRequest, context: grpc.ServicerContext
    ) -> learner_pb2.RegisterReply:
        """Registers (or re-registers) an actor and returns the learner's contract values.

        Aborts INVALID_ARGUMENT naming the field when an id breaks the rules of `transport.ids` or
        `next_seq` (where the incarnation's seq window starts, see `ingest.SeqWindow`) exceeds MAX_SEQ.
        """
        try:
            check_id("field 'actor_id'", request.actor_id)
            check_id("field 'incarnation'", request.incarnation)
            check_id("field 'host'", request.host, allow_empty=True)
            if request.next_seq > MAX_SEQ:
                raise DataError(f"field 'next_seq': {request.next_seq} exceeds the largest seq {MAX_SEQ}")
            rec = self.control.register(
                request.actor_id, request.host, request.num_envs, request.incarnation, request.next_seq
            )
        except DataError as exc:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(exc))
        except TooManyActors as exc:
            context.abort(grpc.StatusCode.RESOURCE_EXHAUSTED, str(exc))
        self.pipeline.forget(request.actor_id, keep_incarnation=request.incarnation)  # older incarnations
        s = self.settings
        return learner_pb2.RegisterReply(
            schema_version=FRAGMENT_SCHEMA_VERSION,
            weight_version=self.hub.version,
            max_unacked=s.max_unacked,
            paused=self.control.paused,
            desired_actors=self.control.desired_actors,
            obs_dim=s.dims.obs,
            amp_dim=s.dims.amp,
            action_dim=s.dims.action,
            restarts=rec.restarts,
        )

    def Heartbeat(  # gRPC method name
        self, request: learner_pb2.HeartbeatRequest, context: grpc.ServicerContext
    ) -> learner_pb2.HeartbeatReply:
        """Refreshes the actor's last-seen time; `known=False` tells it to register again."""
        known = self.control.heartbeat(request.actor_id, request.incarnation, request.policy_version)
        return learner_pb2.HeartbeatReply(
            known=known,
            paused=self.control.paused,
            desired_actors=self.control.desired_actors,
            weight_version=self.hub.version,
        )

    def Control(  # gRPC method name
        self, request: learner_pb2.ControlRequest, context: grpc.ServicerContext
    ) -> learner_pb2.ControlReply:
        """Sets the desired actor count and/or the collection pause; returns the resulting values."""
        desired = request.desired_actors if request.HasField("desired_actors") else None
        paused = request.paused if request.HasField("paused") else None
        try:
            d, p = self.control.set_control(desired, paused)
        except ConfigError as exc:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, f"field 'desired_actors': {exc}")
        return learner_pb2.ControlReply(desired_actors=d, paused=p)

    def GetStatus(  # gRPC method name
        self, request: learner_pb2.StatusRequest, context: grpc.ServicerContext
    ) -> learner_pb2.StatusReply:
        """Returns the status document as JSON (same as GET /status)."""
        return learner_pb2.StatusReply(json=json.dumps(self.status()))

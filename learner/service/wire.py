"""Registers the Learner and the gRPC Health servicers with deserializers that tolerate garbage bytes.

grpc's generated `add_LearnerServicer_to_server` parses requests with `Message.FromString`; on bytes that
are not a valid message that raises inside grpc, which answers `INTERNAL: Exception deserializing
request!` and no learner counter moves. Here a failed parse becomes a `Malformed` placeholder that the
wrapped method turns into INVALID_ARGUMENT (naming the RPC and the parse error) after counting it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import grpc
from google.protobuf.message import DecodeError, Message

from protos.physhsi.v1 import fragment_pb2, health_pb2, learner_pb2

SERVICE_NAME = "physhsi.v1.Learner"
HEALTH_SERVICE_NAME = "grpc.health.v1.Health"
MethodTable = dict[str, tuple[str, type[Message], type[Message]]]

# method -> (kind, request type, response type); kinds: uu unary-unary, us unary-stream, ss stream-stream
_METHODS: MethodTable = {
    "StreamFragments": ("ss", fragment_pb2.TrajectoryFragment, learner_pb2.FragmentAck),
    "SubscribeWeights": ("us", learner_pb2.WeightsRequest, learner_pb2.WeightsUpdate),
    "Register": ("uu", learner_pb2.RegisterRequest, learner_pb2.RegisterReply),
    "Heartbeat": ("uu", learner_pb2.HeartbeatRequest, learner_pb2.HeartbeatReply),
    "Control": ("uu", learner_pb2.ControlRequest, learner_pb2.ControlReply),
    "GetStatus": ("uu", learner_pb2.StatusRequest, learner_pb2.StatusReply),
}
_HEALTH_METHODS: MethodTable = {
    "Check": ("uu", health_pb2.HealthCheckRequest, health_pb2.HealthCheckResponse),
    "Watch": ("us", health_pb2.HealthCheckRequest, health_pb2.HealthCheckResponse),
}
METHODS: dict[str, MethodTable] = {SERVICE_NAME: _METHODS, HEALTH_SERVICE_NAME: _HEALTH_METHODS}


@dataclass(frozen=True)
class Malformed:
    """Stands in for a request whose bytes did not parse as `type_name`."""

    type_name: str
    error: str


def _tolerant(request_type: type[Message]) -> Callable[[bytes], Any]:
    """Returns a deserializer giving the parsed message, or a Malformed placeholder on corrupt bytes."""

    def parse(data: bytes) -> Any:
        try:
            return request_type.FromString(data)
        except (DecodeError, ValueError, RuntimeError) as exc:  # what protobuf raises on corrupt input
            return Malformed(request_type.DESCRIPTOR.full_name, str(exc)[:200])

    return parse


def _abort(context: grpc.ServicerContext, method: str, bad: Malformed, count: Callable[[], None]) -> None:
    count()
    context.abort(
        grpc.StatusCode.INVALID_ARGUMENT,
        f"{method}: request is not a valid {bad.type_name} message ({bad.error or 'unparseable bytes'})",
    )


def _wrap(kind: str, method: str, behavior: Callable[..., Any], count: Callable[[], None]) -> Callable:
    """Returns `behavior` guarded so a Malformed request aborts with INVALID_ARGUMENT after `count()`."""
    if kind == "ss":

        def checked(requests: Iterator[Any], context: grpc.ServicerContext) -> Iterator[Message]:
            for request in requests:
                if isinstance(request, Malformed):
                    _abort(context, method, request, count)
                yield request

        return lambda requests, context: behavior(checked(requests, context), context)

    def unary(request: Any, context: grpc.ServicerContext) -> Any:
        if isinstance(request, Malformed):
            _abort(context, method, request, count)
        return behavior(request, context)

    return unary


def _add_tolerant(service: str, servicer: Any, server: grpc.Server, on_malformed: Callable[[], None]) -> None:
    """Registers every method of `service` (a key of METHODS) implemented by `servicer` on `server`."""
    factories = {
        "uu": grpc.unary_unary_rpc_method_handler,
        "us": grpc.unary_stream_rpc_method_handler,
        "ss": grpc.stream_stream_rpc_method_handler,
    }
    handlers = {
        method: factories[kind](
            _wrap(kind, method, getattr(servicer, method), on_malformed),
            request_deserializer=_tolerant(request_type),
            response_serializer=response_type.SerializeToString,
        )
        for method, (kind, request_type, response_type) in METHODS[service].items()
    }
    server.add_generic_rpc_handlers((grpc.method_handlers_generic_handler(service, handlers),))
    if hasattr(server, "add_registered_method_handlers"):  # grpc >= 1.62 routes registered methods faster
        server.add_registered_method_handlers(service, handlers)


def add_learner_servicer(servicer: Any, server: grpc.Server, on_malformed: Callable[[], None]) -> None:
    """Registers every physhsi.v1.Learner method of `servicer`; `on_malformed()` counts garbage requests."""
    _add_tolerant(SERVICE_NAME, servicer, server, on_malformed)


def add_health_servicer(servicer: Any, server: grpc.Server, on_malformed: Callable[[], None]) -> None:
    """Registers grpc.health.v1.Health (Check, Watch) of `servicer`, garbage requests counted like above."""
    _add_tolerant(HEALTH_SERVICE_NAME, servicer, server, on_malformed)

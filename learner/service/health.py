"""grpc.health.v1 Health service (Check + Watch) over the protocol declared in protos/physhsi/v1/health.proto."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import grpc

from learner.service.limits import StreamBudget
from protos.physhsi.v1 import health_pb2, health_pb2_grpc

SERVING = health_pb2.HealthCheckResponse.SERVING
NOT_SERVING = health_pb2.HealthCheckResponse.NOT_SERVING
SERVICE_UNKNOWN = health_pb2.HealthCheckResponse.SERVICE_UNKNOWN


class HealthServicer(health_pb2_grpc.HealthServicer):
    """Per-service serving status; '' is the whole server."""

    def __init__(self, services: tuple[str, ...] = ("",), streams: StreamBudget | None = None) -> None:
        self.streams = streams or StreamBudget(1 << 30)  # Watch is a long-lived stream like the others
        self._cond = threading.Condition()
        self._status: dict[str, int] = dict.fromkeys(("", *services), SERVING)
        self._closed = False

    def set(self, service: str, status: int) -> None:
        """Sets the status of `service` and wakes Watch streams."""
        with self._cond:
            self._status[service] = status
            self._cond.notify_all()

    def shutdown(self) -> None:
        """Marks every service NOT_SERVING and ends Watch streams."""
        with self._cond:
            for name in self._status:
                self._status[name] = NOT_SERVING
            self._closed = True
            self._cond.notify_all()

    def Check(  # gRPC method name
        self, request: health_pb2.HealthCheckRequest, context: grpc.ServicerContext
    ) -> health_pb2.HealthCheckResponse:
        """Returns the status of `request.service`; NOT_FOUND for an unknown service (as the spec says)."""
        with self._cond:
            status = self._status.get(request.service)
        if status is None:
            context.abort(grpc.StatusCode.NOT_FOUND, f"unknown service {request.service!r}")
        return health_pb2.HealthCheckResponse(status=status)  # type: ignore[arg-type]

    def Watch(  # gRPC method name
        self, request: health_pb2.HealthCheckRequest, context: grpc.ServicerContext
    ) -> Iterator[health_pb2.HealthCheckResponse]:
        """Yields the status of `request.service` now and after every change, until shutdown.

        RESOURCE_EXHAUSTED when the stream budget is used up (Check always answers).
        """
        return self.streams.guard(context, lambda: self._watch(request, context))

    def _watch(
        self, request: health_pb2.HealthCheckRequest, context: grpc.ServicerContext
    ) -> Iterator[health_pb2.HealthCheckResponse]:
        last = None
        while context.is_active():
            with self._cond:
                status = self._status.get(request.service, SERVICE_UNKNOWN)
                if status == last and not self._closed:
                    self._cond.wait(0.5)
                    continue
                closed = self._closed
            if status != last:
                last = status
                yield health_pb2.HealthCheckResponse(status=status)  # type: ignore[arg-type]
            if closed:
                return

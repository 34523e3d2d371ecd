"""A started LearnerService and a gRPC client of it, torn down together (the service integration tests)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from learner.service.server import LearnerService
from transport.client import LearnerClient

Registration = tuple[str, str, int, str]  # (actor id, host, number of envs, incarnation)


@contextlib.contextmanager
def serving(service: LearnerService, register: Registration | None = None) -> Iterator[LearnerClient]:
    """Yields a client of the started `service`, registered as `register` if given; closes the client and
    stops the service afterwards, also when the test fails."""
    try:
        client = LearnerClient(service.grpc_address)
        try:
            if register is not None:
                client.register(*register)
            yield client
        finally:
            client.close()
    finally:
        service.stop()

"""Concurrency limits of the learner's gRPC server: streams have their own budget, short calls never starve."""

from __future__ import annotations

import json
import urllib.request
from collections.abc import Iterator

import grpc
import pytest

from learner.service.health import SERVING
from learner.service.limits import SPARE_STREAMS, STREAMS_PER_ACTOR, ConcurrencyLimits
from learner.service.server import LearnerService
from protos.physhsi.v1 import learner_pb2
from tests.support.recording_core import RecordingCore
from tests.support.service_options import service_options
from tests.support.train_support import wait_for
from transport.client import LearnerClient

OBS, AMP = 10, 16
MAX_ACTORS = 3  # -> 2 x 3 + SPARE_STREAMS long-lived streams


@pytest.fixture
def service() -> Iterator[LearnerService]:
    core = RecordingCore(OBS)
    opts = service_options(
        OBS, AMP, {"actors.max_actors": MAX_ACTORS, "service.grpc_workers": 2, "actors.num_actors": 1}
    )
    svc = LearnerService(core, opts).start()
    yield svc
    svc.stop(final_checkpoint=False)


def _healthz(svc: LearnerService) -> dict:
    with urllib.request.urlopen(f"http://{svc.status_address}/healthz", timeout=5) as resp:
        return json.loads(resp.read())


def _open_weight_stream(client: LearnerClient) -> grpc.Future:
    call = client.stub.SubscribeWeights(learner_pb2.WeightsRequest(have_version=-1), timeout=60)
    next(call)  # the current weights arrive at once: the stream is open and holds a server thread
    return call


def test_limits_scale_with_max_actors() -> None:
    small, large = ConcurrencyLimits.for_actors(4, 16), ConcurrencyLimits.for_actors(200, 16)
    assert small.max_streams == STREAMS_PER_ACTOR * 4 + SPARE_STREAMS
    assert large.max_streams == STREAMS_PER_ACTOR * 200 + SPARE_STREAMS
    assert large.threads == large.max_streams + 16  # short calls keep their own 16 threads


def test_short_calls_succeed_while_streams_fill_the_budget(service: LearnerService) -> None:
    limit = service.limits.max_streams
    assert limit == STREAMS_PER_ACTOR * MAX_ACTORS + SPARE_STREAMS
    client = LearnerClient(service.grpc_address)
    streams = [_open_weight_stream(client) for _ in range(limit)]
    try:
        assert service.streams.open == limit
        with pytest.raises(grpc.RpcError) as refused:  # one stream too many: refused, not queued
            _open_weight_stream(client)
        assert refused.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
        assert "actors.max_actors" in refused.value.details()
        for i in range(3 * limit):  # far more short calls than the 2 reserved threads, all answered
            assert client.register(f"a{i % 5}", "h", 2, "inc").max_unacked > 0
            assert client.heartbeat(f"a{i % 5}", "inc", 0).known
            assert client.health() == SERVING
        assert client.status()["streams"] == {"open": limit, "limit": limit, "refused": 1, "saturated": True}
        health = _healthz(service)
        assert health["ok"] and "saturated" in health["detail"] and "actors.max_actors" in health["detail"]
    finally:
        for call in streams:
            call.cancel()
    wait_for(lambda: service.streams.open == 0, 10, "cancelled streams to give back their slots")
    assert _healthz(service)["detail"] == "serving"
    _open_weight_stream(client).cancel()  # and a new stream is admitted again
    client.close()


def test_desired_actors_is_bounded_by_max_actors(service: LearnerService) -> None:
    client = LearnerClient(service.grpc_address)
    with pytest.raises(grpc.RpcError) as err:
        client.control(desired_actors=2**32 - 1)
    assert err.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert f"actors.max_actors={MAX_ACTORS}" in err.value.details()
    assert client.control(desired_actors=MAX_ACTORS).desired_actors == MAX_ACTORS
    assert service.control.desired_actors == MAX_ACTORS  # the refused value changed nothing
    client.close()

"""Weight broadcast over the learner's gRPC stream and over a real redis-server (incl. Redis restarts),
and control state that survives a learner restart through Redis."""

from __future__ import annotations

import time

import numpy as np
import pytest

from learner.service.server import LearnerService
from learner.service.sink_learner import SinkCore
from learner.service.synthetic import mlp_arrays, synthetic_fragment
from tests.support.redis_server import RedisServer, redis_server  # noqa: F401  (fixture)
from tests.support.service_client import serving
from tests.support.service_options import service_options
from transport.client import LearnerClient
from transport.codec import encode_fragment
from transport.weights_redis import RedisWeightSink, RedisWeightSource, redis_client

OBS, AMP, T, M = 10, 16, 4, 2
ARRAYS = mlp_arrays(np.random.default_rng(0), OBS, (8,), 28)


def _service(redis_url: str = "") -> tuple[LearnerService, SinkCore]:
    core = SinkCore(ARRAYS, T * M)  # every fragment completes a batch: one new version per fragment
    sets = {"service.status_port": -1, "service.max_fragments_per_second_per_actor": 0.0,
            "service.redis_url": redis_url, "service.redis_prefix": "t", "ppo.max_policy_lag": 1000}  # fmt: skip
    opts = service_options(OBS, AMP, sets)
    return LearnerService(core, opts).start(), core


def _push(client: LearnerClient, seqs: range, inc: str = "i0") -> None:
    stream = client.fragment_stream(max_unacked=2)
    for seq in seqs:
        frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation=inc, seq=seq,
                                  steps=T, envs=M, obs_dim=OBS, amp_dim=AMP)  # fmt: skip
        stream.send(encode_fragment(frag), timeout=10)
    assert stream.flush(timeout=10)
    stream.close()


def _wait_version(service: LearnerService, version: int) -> None:
    deadline = time.monotonic() + 10
    while service.hub.version < version:
        assert time.monotonic() < deadline, f"learner stuck at version {service.hub.version}"
        time.sleep(0.01)


def test_grpc_subscribers_get_only_newer_versions() -> None:
    service, _ = _service()
    with serving(service, ("a0", "h", M, "i0")) as client:
        sources = [client.weights(f"s{i}") for i in range(3)]
        for src in sources:
            snap = src.poll(-1, timeout=10)
            assert snap is not None and snap.version == 0
            assert np.array_equal(snap.arrays["net.0.weight"], ARRAYS["net.0.weight"])
            assert src.poll(0, timeout=0.2) is None  # pull-gated: nothing newer than what we have
        _push(client, range(2))
        _wait_version(service, 2)
        for src in sources:
            snap = src.poll(0, timeout=10)
            while snap is not None and snap.version < 2:
                snap = src.poll(snap.version, timeout=10)
            assert snap is not None and snap.version == 2 and int(snap.arrays["version"]) == 2
            assert src.received <= 3  # versions 0..2 at most, never a repeat
            src.close()


@pytest.mark.redis
def test_redis_backend_is_atomic_and_pull_gated(redis_server: RedisServer) -> None:  # noqa: F811
    sink = RedisWeightSink(redis_client(redis_server.url), "t")
    source = RedisWeightSource(redis_client(redis_server.url), "t", poll_interval=0.05)
    assert source.poll(-1, timeout=0.1) is None  # nothing published yet
    sink.publish(3, ARRAYS)
    snap = source.poll(-1, timeout=2)
    assert snap is not None and snap.version == 3 and source.fetches == 1
    assert np.array_equal(snap.arrays["log_std"], ARRAYS["log_std"])
    assert source.poll(3, timeout=0.2) is None and source.fetches == 1  # no download without a newer version
    raw = redis_server.client()
    assert int(raw.get("t:weights:version")) == 3  # type: ignore[arg-type]
    sink.publish(4, ARRAYS)
    snap = source.poll(3, timeout=2)
    assert snap is not None and snap.version == 4
    sink.close()
    source.close()


@pytest.mark.redis
def test_weights_flow_through_a_redis_restart(redis_server: RedisServer) -> None:  # noqa: F811
    service, _ = _service(redis_server.url)
    with serving(service, ("a0", "h", M, "i0")) as client:
        source = RedisWeightSource(redis_client(redis_server.url), "t", poll_interval=0.05)
        _push(client, range(2))
        _wait_version(service, 2)
        snap = source.poll(-1, timeout=5)
        while snap is not None and snap.version < 2:
            snap = source.poll(snap.version, timeout=5)
        assert snap is not None and snap.version == 2
        redis_server.stop()
        _push(client, range(2, 4))  # the learner keeps training while Redis is down
        _wait_version(service, 4)
        assert source.poll(2, timeout=0.3) is None  # subscriber rides out the outage without raising
        redis_server.start()  # comes back EMPTY (no persistence): the learner must repair it
        snap = source.poll(2, timeout=10)
        assert snap is not None and snap.version == 4
        raw = redis_server.client()
        deadline = time.monotonic() + 10
        while not raw.hexists("t:actors", "a0"):  # the control mirror is rewritten too
            assert time.monotonic() < deadline
            time.sleep(0.05)
        _push(client, range(4, 5))
        snap = source.poll(4, timeout=10)
        assert snap is not None and snap.version == 5
        source.close()


@pytest.mark.redis
def test_control_state_survives_learner_restart(redis_server: RedisServer) -> None:  # noqa: F811
    with serving(_service(redis_server.url)[0], ("a0", "host-a", M, "i0")) as client:
        reply = client.control(desired_actors=7, paused=True)
        assert (reply.desired_actors, reply.paused) == (7, True)
    second, _ = _service(redis_server.url)
    with serving(second) as client:
        beat = client.heartbeat("a0", "i0", 0)
        assert beat.known and beat.paused and beat.desired_actors == 7  # no re-register needed
        assert client.register("a0", "host-a", M, "i1").restarts == 1  # a new incarnation is one restart
        actors = second.status()["actors"]
        assert [(a["id"], a["host"], a["restarts"]) for a in actors] == [("a0", "host-a", 1)]

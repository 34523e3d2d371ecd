"""Untrusted actor ids over a real gRPC server on loopback (issue 17, part A, bug 4).

Ids are 1-128 characters of [A-Za-z0-9._:@/-]; rejected input creates no per-id state (rate buckets, seq
windows, stats rows); registrations that stop heartbeating expire with all their per-actor state.
"""

from __future__ import annotations

import gc
import json
import logging
import time
import tracemalloc
from collections.abc import Iterator

import grpc
import numpy as np
import pytest

from launch.cli.main import main as cli_main
from learner.service.server import LearnerService
from learner.service.status.http import StatusHTTPServer
from learner.service.synthetic import synthetic_fragment
from protos.physhsi.v1 import fragment_pb2, learner_pb2
from tests.support.recording_core import RecordingCore
from tests.support.redis_server import RedisServer, redis_server  # noqa: F401  (fixture)
from tests.support.service_client import serving
from tests.support.service_options import service_options
from transport.client import LearnerClient
from transport.codec import encode_fragment

OBS, AMP, T, M = 10, 16, 4, 2


def _service(sets: dict[str, object] | None = None) -> LearnerService:
    core = RecordingCore(OBS)
    return LearnerService(
        core, service_options(OBS, AMP, {"service.status_port": -1, **(sets or {})})
    ).start()


@pytest.fixture
def served() -> Iterator[tuple[LearnerService, LearnerClient]]:
    service = _service()
    with serving(service) as client:
        yield service, client


def _msg(actor: str = "a0", inc: str = "i0", seq: int = 0) -> fragment_pb2.TrajectoryFragment:
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id="x", incarnation="y", seq=seq,
                              steps=T, envs=M, obs_dim=OBS, amp_dim=AMP)  # fmt: skip
    msg = encode_fragment(frag)
    msg.actor_id, msg.incarnation = actor, inc  # set on the wire: the encoder does not check ids
    return msg


def _stream_error(client: LearnerClient, msg: fragment_pb2.TrajectoryFragment) -> grpc.RpcError | None:
    try:
        list(client.stub.StreamFragments(iter([msg]), timeout=10))
    except grpc.RpcError as exc:
        return exc
    return None


def _state_sizes(service: LearnerService) -> dict[str, int]:
    sizes = service.pipeline.state_sizes()
    return {**sizes, "stats": len(service.tracker.actor_stats()), "actors": len(service.control.actors())}


@pytest.mark.parametrize(
    ("actor_id", "incarnation", "host", "field"),
    [("x" * (1 << 20), "i0", "h", "actor_id"),  # 1 MB
     ("\x1b[31mred", "i0", "h", "actor_id"),  # would recolour `physhsi status`
     ("a b", "i0", "h", "actor_id"),
     ("a0", "", "h", "incarnation"),
     ("a0", "i\n0", "h", "incarnation"),
     ("a0", "i0", "h\x07", "host"),
     ("a0", "i0", "h" * 129, "host")],
)  # fmt: skip
def test_register_refuses_long_and_odd_ids(
    served: tuple[LearnerService, LearnerClient], actor_id: str, incarnation: str, host: str, field: str
) -> None:
    service, client = served
    with pytest.raises(grpc.RpcError) as info:
        client.register(actor_id, host, M, incarnation)
    assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    details = info.value.details() or ""
    assert f"'{field}'" in details and "\x1b" not in details and len(details) < 300  # the value is not echoed
    assert _state_sizes(service) == {"buckets": 0, "seq_windows": 0, "stats": 0, "actors": 0}
    assert service.status()["actors"] == []


def test_longest_allowed_id_and_all_allowed_characters_register(
    served: tuple[LearnerService, LearnerClient],
) -> None:
    service, client = served
    for actor_id in ("a" * 128, "Ray-Actor_0.local:1@node/7"):
        client.register(actor_id, "node-1.cluster.local", M, "inc-0")
    assert {r["id"] for r in service.status()["actors"]} == {"a" * 128, "Ray-Actor_0.local:1@node/7"}


def test_rejected_fragments_with_distinct_ids_leave_no_state(
    served: tuple[LearnerService, LearnerClient],
) -> None:
    service, client = served
    client.register("a0", "h", M, "i0")
    assert _stream_error(client, _msg()) is None
    baseline = _state_sizes(service)
    assert baseline == {"buckets": 1, "seq_windows": 1, "stats": 1, "actors": 1}
    for i in range(40):  # the report: 40 distinct 2 MB ids grew the learner by 84 MB
        err = _stream_error(client, _msg(actor=f"{i:02d}" + "z" * (2 << 20)))
        assert err is not None and err.code() == grpc.StatusCode.INVALID_ARGUMENT
    for i in range(10):  # well-formed but never registered
        err = _stream_error(client, _msg(actor=f"ghost-{i}"))
        assert err is not None and "not registered" in (err.details() or "")
    assert _state_sizes(service) == baseline
    status = service.status()
    assert status["fragments"]["rejected"] == 50 and status["samples"]["received"] == T * M
    assert [r["id"] for r in status["actors"]] == ["a0"] and status["actors"][0]["rejects"] == 0


def test_rejected_fragments_with_distinct_2mb_ids_do_not_grow_the_learner(
    served: tuple[LearnerService, LearnerClient],
) -> None:
    """The report's numbers (40 ids of 2 MB: +84 MB, never freed), measured with tracemalloc: the learner
    runs in this process, so every Python object its threads keep (dict keys, stats rows) is traced."""
    service, client = served
    client.register("a0", "h", M, "i0")
    assert _stream_error(client, _msg()) is None
    for i in range(3):  # warm-up: grpc's and the tracker's first-use allocations are not the point
        assert _stream_error(client, _msg(actor=f"w{i}" + "z" * (2 << 20))) is not None
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for i in range(40):
            err = _stream_error(client, _msg(actor=f"{i:02d}" + "z" * (2 << 20)))
            assert err is not None and err.code() == grpc.StatusCode.INVALID_ARGUMENT
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 5 * 2**20, f"40 rejected 2 MB ids grew the learner by {grown / 2**20:.1f} MB"
    assert service.status()["fragments"]["rejected"] == 43


def test_registrations_that_stop_heartbeating_expire_with_their_state() -> None:
    service = _service({"actors.expire_after_seconds": 1.0})
    with serving(service) as client:
        client.register("quiet", "h", M, "i0")
        client.register("alive", "h", M, "i0")
        assert _stream_error(client, _msg(actor="quiet")) is None
        assert _stream_error(client, _msg(actor="alive")) is None
        assert _state_sizes(service) == {"buckets": 2, "seq_windows": 2, "stats": 2, "actors": 2}
        deadline = time.monotonic() + 10.0
        while [r.actor_id for r in service.control.actors()] != ["alive"]:  # the maintenance tick expires
            assert time.monotonic() < deadline, "the silent registration did not expire"
            assert client.heartbeat("alive", "i0", 0).known
            time.sleep(0.2)
        assert _state_sizes(service) == {"buckets": 1, "seq_windows": 1, "stats": 1, "actors": 1}
        assert not client.heartbeat("quiet", "i0", 0).known  # tells the actor to register again
        err = _stream_error(client, _msg(actor="quiet", seq=1))
        assert err is not None and "not registered" in (err.details() or "")
        assert err.code() == grpc.StatusCode.FAILED_PRECONDITION  # retryable, not fatal to the actor
        client.register("quiet", "h", M, "i0")
        assert _stream_error(client, _msg(actor="quiet", seq=1)) is None


def test_expiry_also_removes_the_redis_copy(redis_server: RedisServer) -> None:  # noqa: F811
    with serving(
        _service({"actors.expire_after_seconds": 0.5, "service.redis_url": redis_server.url})
    ) as client:
        client.register("quiet", "h", M, "i0")
        client.register("alive", "h", M, "i0")
        assert redis_server.client().hkeys("physhsi:actors") != []
        deadline = time.monotonic() + 10.0
        while sorted(redis_server.client().hkeys("physhsi:actors")) != [b"alive"]:
            assert time.monotonic() < deadline, "the expired record stayed in redis"
            client.heartbeat("alive", "i0", 0)
            time.sleep(0.1)
    restarted = _service({"service.redis_url": redis_server.url})  # a learner restart does not bring it back
    try:
        assert [r.actor_id for r in restarted.control.actors()] == ["alive"]
    finally:
        restarted.stop()


def test_registered_actor_count_is_capped() -> None:
    service = _service({"service.max_registered_actors": 2})
    with serving(service) as client:
        client.register("a0", "h", M, "i0")
        client.register("a1", "h", M, "i0")
        with pytest.raises(grpc.RpcError) as info:
            client.register("a2", "h", M, "i0")
        assert info.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
        assert "service.max_registered_actors=2" in (info.value.details() or "")
        reply = client.register("a1", "h", M, "i1")  # a known id may re-register (a restart)
        assert reply.restarts == 1 and len(service.control.actors()) == 2


def test_a_new_incarnation_drops_the_old_seq_window(served: tuple[LearnerService, LearnerClient]) -> None:
    service, client = served
    for inc in ("i0", "i1", "i2"):
        client.register("a0", "h", M, inc)
        acks = list(client.stub.StreamFragments(iter([_msg(inc=inc)]), timeout=10))
        assert acks[0].result == learner_pb2.ACK_RESULT_ACCEPTED
    assert service.pipeline.state_sizes() == {"buckets": 1, "seq_windows": 1}


def test_an_expired_actor_re_registers_and_loses_no_fragment() -> None:
    """The real FragmentStream: a fragment sent after the registration expired is delivered once the
    stream's reconnect hook has registered again (FAILED_PRECONDITION is retried, not fatal)."""
    service = _service({"actors.expire_after_seconds": 0.5})
    with serving(service) as client:
        stream = client.fragment_stream(2, register=("sleepy", "h", M, "i0"))  # registers on connect
        stream.send(_msg(actor="sleepy", seq=0))
        assert stream.flush(timeout=10.0) and stream.results["ACK_RESULT_ACCEPTED"] == 1
        deadline = time.monotonic() + 10.0
        while service.control.actors():  # silent past the expiry (a paused or swapped-out actor)
            assert time.monotonic() < deadline, "the silent registration did not expire"
            time.sleep(0.1)
        stream.send(_msg(actor="sleepy", seq=1))
        assert stream.flush(timeout=10.0) and stream.error is None
        assert stream.results["ACK_RESULT_ACCEPTED"] == 2 and stream.reconnects >= 1
        assert [r.actor_id for r in service.control.actors()] == ["sleepy"]
        stream.close()


def _record(actor_id: str, **kw: object) -> str:
    now = time.time()
    rec = {"actor_id": actor_id, "host": "h", "num_envs": M, "incarnation": "i0", "registered_at": now,
           "last_seen": now, **kw}  # fmt: skip
    return json.dumps(rec)


def test_redis_records_with_bad_ids_are_dropped_at_load(
    redis_server: RedisServer,  # noqa: F811
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Register refuses these ids, but Redis is not the learner's own memory (a foreign writer, an older
    learner, a hand edit): a restarted learner must not load them into its registry and status."""
    records = {
        "a0": _record("a0"),
        "\x1b[31mred": _record("\x1b[31mred"),
        "x" * (1 << 20): _record("x" * (1 << 20)),
        "b0": _record("b0", incarnation="i\n0"),
        "c0": _record("c0", host="h\x07"),
        "d0": _record("someone-else"),
    }
    redis_server.client().hset("physhsi:actors", mapping=records)  # type: ignore[arg-type]
    with caplog.at_level(logging.WARNING, logger="learner.service.control"):
        service = _service({"service.redis_url": redis_server.url})
    try:
        assert [r.actor_id for r in service.control.actors()] == ["a0"]
        assert [r["id"] for r in service.status()["actors"]] == ["a0"]
        warned = [r.getMessage() for r in caplog.records if "ignoring actor record" in r.getMessage()]
        assert len(warned) == 5 and all("\x1b" not in w and "\x07" not in w and len(w) < 300 for w in warned)
        client = redis_server.client()
        deadline = time.monotonic() + 10.0
        while client.hkeys("physhsi:actors") != [b"a0"]:  # the maintenance sync rewrites the mirror
            assert time.monotonic() < deadline, "the dropped records stayed in redis"
            time.sleep(0.1)
    finally:
        service.stop()


def test_physhsi_status_escapes_control_characters_in_ids(
    served: tuple[LearnerService, LearnerClient], capsys: pytest.CaptureFixture[str]
) -> None:
    """A status document from a learner that still lets such ids through (an older one, or one reading a
    Redis someone wrote to) over real HTTP: `physhsi status` prints them escaped, never raw."""
    service, client = served
    client.register("a0", "h", M, "i0")
    doc = service.status()
    evil = {"id": "\x1b[31mred", "host": "h\x07\x1b]0;title\x07", "incarnation": "i\n0\u202e"}
    doc["actors"].append({**doc["actors"][0], **evil})
    doc["losses"] = {"\x1b[2Jloss": 1.0}
    http = StatusHTTPServer("127.0.0.1", 0, lambda: doc, lambda: (True, "serving")).start()
    try:
        assert cli_main(["status", "--learner", f"127.0.0.1:{http.port}"]) == 0
    finally:
        http.stop()
    out = capsys.readouterr().out
    assert all(c.isprintable() or c == "\n" for c in out), [c for c in out if not c.isprintable()][:5]
    assert "\\x1b[31mred" in out and "h\\x07\\x1b]0;title\\x07" in out and "i\\n0\\u202e" in out
    assert "\\x1b[2Jloss=1" in out
    rows = [line for line in out.splitlines() if line.startswith(("a0 ", "\\x1b[31mred "))]
    assert len(rows) == 2  # one table row each: the escaped newline does not break the table

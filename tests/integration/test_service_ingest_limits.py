"""Input limits of the learner service over a real gRPC server on loopback (issue 17, part A).

Finite but absurd values, per-episode flags outside {0, 1}, far-future seqs, negative shapes and garbage
protobuf bytes must each be refused with INVALID_ARGUMENT naming what is wrong, counted, and must leave
the learner's counters and queue as they were.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

import grpc
import numpy as np
import pytest

from learner.service.server import LearnerService
from learner.service.synthetic import synthetic_fragment
from learner.service.wire import METHODS
from physhsi.config import load_config
from physhsi.fragment import ValueBounds
from protos.physhsi.v1 import fragment_pb2, health_pb2, learner_pb2
from tests.support.recording_core import RecordingCore
from tests.support.service_client import serving
from tests.support.service_options import service_options
from tests.support.train_support import wait_for
from transport.client import LearnerClient
from transport.codec import encode_fragment, encode_tensor

OBS, AMP, T, M = 10, 16, 4, 2
Mutation = Callable[[fragment_pb2.TrajectoryFragment], None]
# (service, method) of every RPC the server registers: the learner's and Health's
EVERY_RPC = [(rpc, method) for rpc, table in METHODS.items() for method in table]


@pytest.fixture
def served() -> Iterator[tuple[LearnerService, RecordingCore, LearnerClient]]:
    core = RecordingCore(OBS)
    sets = {"service.status_port": -1, "service.max_fragments_per_second_per_actor": 0.0}
    service = LearnerService(core, service_options(OBS, AMP, sets)).start()
    with serving(service, ("a0", "h", M, "i0")) as client:
        yield service, core, client


def _msg(seq: int = 0, episodes: bool = False) -> fragment_pb2.TrajectoryFragment:
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                              steps=T, envs=M, obs_dim=OBS, amp_dim=AMP,
                              timeout_prob=0.3 if episodes else 0.0)  # fmt: skip
    return encode_fragment(frag)


def _send(client: LearnerClient, *msgs: fragment_pb2.TrajectoryFragment) -> tuple[list, grpc.RpcError | None]:
    """Returns (acks received, the error that ended the stream or None)."""
    acks: list = []
    try:
        for ack in client.stub.StreamFragments(iter(msgs), timeout=10):
            acks.append(ack)
    except grpc.RpcError as exc:
        return acks, exc
    return acks, None


def _set_first(tensor: fragment_pb2.Tensor, value: float) -> None:
    arr = np.frombuffer(tensor.data, np.float32).copy()
    arr[0] = value
    tensor.data = arr.tobytes()


@pytest.mark.parametrize(
    ("field", "mutate"),
    [("obs", lambda m: _set_first(m.obs, 3.4e38)),
     ("obs", lambda m: _set_first(m.obs, -3.4e38)),
     ("amp_obs", lambda m: _set_first(m.amp_obs, 3.4e38)),
     ("actions", lambda m: _set_first(m.actions, -1e3)),
     ("logp", lambda m: _set_first(m.logp, -3e38)),
     ("task_rewards", lambda m: _set_first(m.task_rewards, 1e9)),
     ("episode_returns", lambda m: _set_first(m.episode_stats.returns, 3e38)),
     ("episode_successes", lambda m: encode_tensor(np.array([7.0, -3.0] + [1.0] * (len(
         m.episode_stats.successes.data) // 4 - 2), np.float32), m.episode_stats.successes))],
)  # fmt: skip
def test_extreme_finite_values_are_rejected_and_change_nothing(
    served: tuple[LearnerService, RecordingCore, LearnerClient], field: str, mutate: Mutation
) -> None:
    service, core, client = served
    bad = _msg(1, episodes=True)
    assert len(bad.episode_stats.successes.data) >= 8  # at least two finished episodes to corrupt
    mutate(bad)
    before = service.status()
    acks, err = _send(client, bad)
    assert not acks and err is not None and err.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert f"'{field}'" in (err.details() or "")
    after = service.status()
    assert after["fragments"]["rejected"] == 1 and after["fragments"]["fragments_accepted"] == 0
    assert after["samples"] == before["samples"] and after["episodes"] == before["episodes"]
    assert core.fragments == [] and after["queue"]["depth"] == 0
    acks, err = _send(client, _msg(1, episodes=True))  # the honest fragment with the same seq is welcome
    assert err is None and acks[0].result == learner_pb2.ACK_RESULT_ACCEPTED


def test_value_bounds_come_from_the_config() -> None:
    cfg = load_config(None, ["service.max_abs_obs=20", "service.max_abs_reward=0.5", "service.seq_window=7"])
    sets = {"service.status_port": -1, "service.max_fragments_per_second_per_actor": 0.0}
    opts = service_options(OBS, AMP, sets, cfg=cfg)
    core = RecordingCore(OBS, 10**9, keep=10)
    service = LearnerService(core, opts).start()
    limits = service.pipeline.limits  # the config section itself, not copies of its fields
    assert limits.service is opts.service and limits.service.seq_window == 7
    assert limits.bounds == ValueBounds(obs=20.0, reward=0.5)
    client = LearnerClient(service.grpc_address)
    client.register("a0", "h", M, "i0")
    msg = _msg(0)
    encode_tensor(np.full((T, M), 0.75, np.float32), msg.task_rewards)  # fine by default, not here
    err = _send(client, msg)[1]
    assert err is not None and "'task_rewards'" in (err.details() or "") and "limit 0.5" in err.details()
    client.close()
    service.stop()


def test_seq_far_ahead_is_rejected_and_later_seqs_still_count(
    served: tuple[LearnerService, RecordingCore, LearnerClient],
) -> None:
    service, core, client = served
    acks, err = _send(client, _msg(0))
    assert err is None and acks[0].result == learner_pb2.ACK_RESULT_ACCEPTED
    far = _msg(1)
    far.seq = 2**64 - 1
    acks, err = _send(client, far)
    assert err is not None and err.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "'seq'" in (err.details() or "")
    lead = _msg(1)
    lead.seq = 4096 + 1  # newest is 0: one past the window
    err = _send(client, lead)[1]
    assert err is not None and "'seq'" in (err.details() or "") and "seq_window=4096" in err.details()
    acks, err = _send(client, _msg(1), _msg(2))  # before the fix: both "duplicates" of 2^64-1
    assert err is None and [a.result for a in acks] == [learner_pb2.ACK_RESULT_ACCEPTED] * 2
    status = service.status()
    assert status["fragments"]["duplicates"] == 0 and status["fragments"]["rejected"] == 2
    assert status["samples"]["received"] == 3 * T * M  # the rejected seqs are not counted
    assert [f.seq for f in core.fragments] == [0, 1, 2]


def test_samples_received_counts_only_validated_fragments(
    served: tuple[LearnerService, RecordingCore, LearnerClient],
) -> None:
    service, _, client = served
    negative = _msg(0)
    negative.actions.shape[:] = [-(10**9), 1, 28]
    huge = _msg(0)
    huge.obs.shape[:] = [2**40, 2**40, 1]
    for bad in (negative, huge):
        assert _send(client, bad)[1] is not None
    status = service.status()
    assert status["samples"]["received"] == 0 and status["fragments"]["fragments_received"] == 2
    assert _send(client, _msg(0))[1] is None
    assert service.status()["samples"]["received"] == T * M


def _raw_call(service: LearnerService, rpc: str, method: str, payload: bytes) -> grpc.RpcError:
    """Sends `payload` as the request bytes of `rpc`.`method`; returns the RpcError it must end with."""
    channel = grpc.insecure_channel(service.grpc_address)
    kind = METHODS[rpc][method][0]
    path = f"/{rpc}/{method}"
    ident: Callable[[bytes], bytes] = lambda b: b  # noqa: E731 - raw bytes both ways
    try:
        if kind == "ss":
            list(channel.stream_stream(path, ident, ident)(iter([payload]), timeout=10))
        elif kind == "us":
            list(channel.unary_stream(path, ident, ident)(payload, timeout=10))
        else:
            channel.unary_unary(path, ident, ident)(payload, timeout=10)
    except grpc.RpcError as exc:
        return exc
    finally:
        channel.close()
    raise AssertionError(f"{method} accepted garbage bytes")


@pytest.mark.parametrize(("rpc", "method"), EVERY_RPC)
def test_garbage_protobuf_bytes_are_invalid_argument_and_counted(
    served: tuple[LearnerService, RecordingCore, LearnerClient], rpc: str, method: str
) -> None:
    service, _, client = served
    err = _raw_call(service, rpc, method, b"\xff\xff\xff\xff\x0f garbage")
    assert err.code() == grpc.StatusCode.INVALID_ARGUMENT, err.details()  # before: INTERNAL for Health
    request_type = METHODS[rpc][method][1].DESCRIPTOR.full_name
    assert f"not a valid {request_type} message" in (err.details() or "")
    status = service.status()
    assert status["fragments"]["malformed"] == 1 and status["samples"]["received"] == 0
    assert _send(client, _msg(0))[1] is None  # the service is unharmed
    assert service.healthy()[0] and client.health() == health_pb2.HealthCheckResponse.SERVING


@pytest.mark.parametrize(("module", "name"), [(learner_pb2, "Learner"), (health_pb2, "Health")])
def test_every_rpc_gets_the_tolerant_deserializer(module: Any, name: str) -> None:
    service = module.DESCRIPTOR.services_by_name[name]
    assert {m.name: m.input_type.full_name for m in service.methods} == {
        method: spec[1].DESCRIPTOR.full_name for method, spec in METHODS[service.full_name].items()
    }


def test_a_far_first_seq_is_rejected_and_the_incarnation_still_counts_from_zero(
    served: tuple[LearnerService, RecordingCore, LearnerClient],
) -> None:
    service, core, client = served
    for first in (2**53 - 1, 4096):  # a fresh incarnation registers next_seq=0: its first seq is < 4096
        far = _msg(0)
        far.seq = first
        acks, err = _send(client, far)
        assert not acks and err is not None and err.code() == grpc.StatusCode.INVALID_ARGUMENT
        assert "'seq'" in (err.details() or "") and "seq_window=4096" in err.details()
    assert service.pipeline.state_sizes()["seq_windows"] == 0  # a refused first seq leaves no window
    acks, err = _send(client, _msg(0), _msg(1))  # before the fix: "duplicates" of 2^53-1
    assert err is None and [a.result for a in acks] == [learner_pb2.ACK_RESULT_ACCEPTED] * 2
    status = service.status()
    assert status["fragments"]["rejected"] == 2 and status["fragments"]["duplicates"] == 0
    wait_for(lambda: len(core.fragments) == 2, 10, "the training loop to take both fragments")
    assert [f.seq for f in core.fragments] == [0, 1]


def test_register_next_seq_anchors_the_first_seq(
    served: tuple[LearnerService, RecordingCore, LearnerClient],
) -> None:
    service, core, client = served
    client.register("a0", "h", M, "i1", next_seq=50_000)  # an actor that kept counting
    old = _msg(0)
    old.incarnation, old.seq = "i1", 50_000 + 4096
    err = _send(client, old)[1]
    assert err is not None and "50000 (the registered next_seq)" in (err.details() or "")
    msgs = [_msg(s) for s in (50_001, 50_000)]
    for msg in msgs:
        msg.incarnation = "i1"
    acks, err = _send(client, *msgs)
    assert err is None and [a.result for a in acks] == [learner_pb2.ACK_RESULT_ACCEPTED] * 2
    wait_for(lambda: len(core.fragments) == 2, 10, "the training loop to take both fragments")
    assert [f.seq for f in core.fragments] == [50_001, 50_000]
    assert service.status()["fragments"]["rejected"] == 1
    with pytest.raises(grpc.RpcError) as info:
        client.register("a0", "h", M, "i2", next_seq=2**53)
    assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT and "'next_seq'" in info.value.details()


def test_an_actor_past_the_window_survives_a_learner_restart() -> None:
    """The real FragmentStream keeps counting across a restart and re-registers with where it stands, so
    its first fragment to the new learner (seq 12, window 4) is accepted, not refused as far ahead."""
    sets = {
        "service.status_port": -1,
        "service.max_fragments_per_second_per_actor": 0.0,
        "service.seq_window": 4,
    }
    opts = service_options(OBS, AMP, sets)
    core = RecordingCore(OBS)
    service = LearnerService(core, opts).start()
    client = LearnerClient(service.grpc_address)
    stream = client.fragment_stream(2, register=("a0", "h", M, "i0"))
    try:
        for seq in range(12):
            stream.send(_msg(seq), timeout=10.0)
        assert stream.flush(timeout=10.0) and stream.results["ACK_RESULT_ACCEPTED"] == 12
        service.stop()
        core = RecordingCore(OBS)
        service = LearnerService(
            core, replace(opts, service=replace(opts.service, grpc_port=service.grpc_port))
        ).start()
        stream.send(_msg(12), timeout=10.0)
        stream.send(_msg(13), timeout=10.0)
        assert stream.flush(timeout=30.0), "the fragments never reached the restarted learner"
        assert stream.error is None and stream.results["ACK_RESULT_ACCEPTED"] == 14
        wait_for(lambda: len(core.fragments) == 2, 10, "the training loop to take both fragments")
        assert [f.seq for f in core.fragments] == [12, 13] and service.control.get("a0").next_seq == 12
    finally:
        stream.close()
        client.close()
        service.stop()

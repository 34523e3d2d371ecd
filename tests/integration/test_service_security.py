"""Token auth (gRPC + HTTP), safe-bind refusal, message-size limit, malformed tensors on the wire, rate limit."""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Callable, Iterator

import grpc
import numpy as np
import pytest

from learner.service.health import SERVING
from learner.service.server import LearnerService
from learner.service.synthetic import synthetic_fragment
from physhsi.errors import ConfigError, DataError
from protos.physhsi.v1 import fragment_pb2
from tests.support.recording_core import RecordingCore
from tests.support.service_client import serving
from tests.support.service_options import service_options
from transport.client import LearnerClient, LearnerRejected
from transport.codec import FRAGMENT_SCHEMA_VERSION, encode_fragment, encode_tensor

OBS, AMP, T, M = 10, 16, 4, 2
TOKEN = "s3cret-token"


def _core() -> RecordingCore:
    return RecordingCore(OBS)


def _service(sets: dict[str, object] | None = None) -> LearnerService:
    base: dict[str, object] = {"service.max_fragments_per_second_per_actor": 0.0}
    return LearnerService(_core(), service_options(OBS, AMP, {**base, **(sets or {})})).start()


def _msg(seq: int = 0, steps: int = T) -> fragment_pb2.TrajectoryFragment:
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                              steps=steps, envs=M, obs_dim=OBS, amp_dim=AMP)  # fmt: skip
    return encode_fragment(frag)


def _http(url: str, token: str | None = None) -> int:
    req = urllib.request.Request(url)
    if token is not None:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=5) as resp:
            return int(resp.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)


def test_non_loopback_bind_needs_a_token() -> None:
    opts = service_options(OBS, AMP, {"service.bind": "0.0.0.0"})
    with pytest.raises(ConfigError, match="token"):
        LearnerService(_core(), opts)  # refused before anything binds


@pytest.fixture
def secured() -> Iterator[LearnerService]:
    service = _service({"service.token": TOKEN})
    yield service
    service.stop()


@pytest.mark.parametrize("token", ["", "wrong-token"])
def test_grpc_without_the_right_token_is_unauthenticated(secured: LearnerService, token: str) -> None:
    client = LearnerClient(secured.grpc_address, token=token)
    with pytest.raises(grpc.RpcError) as info:
        client.register("a0", "h", M, "i0")
    assert info.value.code() == grpc.StatusCode.UNAUTHENTICATED
    stream = client.fragment_stream(max_unacked=2)
    with pytest.raises(LearnerRejected) as rejected:  # the refusal may arrive before or after the send
        stream.send(_msg(), timeout=5)
        stream.flush(timeout=10)
    assert rejected.value.code == grpc.StatusCode.UNAUTHENTICATED
    weights = client.weights()
    with pytest.raises(grpc.RpcError):
        weights.poll(-1, timeout=5)
    assert client.health() == SERVING  # the health service stays open for probes
    for close in (stream.close, weights.close, client.close):
        close()
    assert secured.status()["fragments"]["fragments_received"] == 0


def test_grpc_with_the_token_works(secured: LearnerService) -> None:
    client = LearnerClient(secured.grpc_address, token=TOKEN)
    assert client.register("a0", "h", M, "i0").max_unacked == 2
    stream = client.fragment_stream(max_unacked=2)
    stream.send(_msg(), timeout=5)
    assert stream.flush(timeout=10)
    weights = client.weights()
    assert weights.poll(-1, timeout=10) is not None
    for close in (stream.close, weights.close, client.close):
        close()


def test_http_token(secured: LearnerService) -> None:
    base = f"http://{secured.status_address}"
    assert _http(f"{base}/status") == 401
    assert _http(f"{base}/metrics", "nope") == 401
    assert _http(f"{base}/status", TOKEN) == 200
    assert _http(f"{base}/metrics", TOKEN) == 200
    assert _http(f"{base}/healthz") == 200


def test_oversized_message_is_refused() -> None:
    service = _service({"service.max_message_bytes": 64 * 1024, "service.status_port": -1})
    client = LearnerClient(service.grpc_address, max_message_bytes=1 << 24)
    client.register("a0", "h", M, "i0")
    big = _msg(steps=400)  # 400 x 2 x (10 + 16 + 28 + ...) float32: ~ 0.2 MB
    assert big.ByteSize() > 64 * 1024
    call = client.stub.StreamFragments(iter([big]))
    with pytest.raises(grpc.RpcError) as info:
        list(call)
    assert info.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
    small_limit = LearnerClient(service.grpc_address, max_message_bytes=64 * 1024)
    stream = small_limit.fragment_stream(max_unacked=2)
    with pytest.raises(DataError, match="max_message_bytes"):
        stream.send(big)  # the client helper refuses locally, before the wire
    stream.send(_msg(), timeout=5)
    assert stream.flush(timeout=10)  # the learner is unharmed
    for close in (stream.close, small_limit.close, client.close):
        close()
    service.stop()


def _wrong_bytes(m: fragment_pb2.TrajectoryFragment) -> None:
    m.obs.data = m.obs.data[:-1]


def _wrong_dtype(m: fragment_pb2.TrajectoryFragment) -> None:
    encode_tensor(np.zeros((T, M, 28), np.float64), m.actions)


def _nan_reward(m: fragment_pb2.TrajectoryFragment) -> None:
    m.task_rewards.data = np.full((T, M), np.nan, np.float32).tobytes()


def _schema(m: fragment_pb2.TrajectoryFragment) -> None:
    m.schema_version = FRAGMENT_SCHEMA_VERSION + 7


def _wrong_shape(m: fragment_pb2.TrajectoryFragment) -> None:
    encode_tensor(np.zeros((T, M), np.float32), m.amp_obs)


@pytest.mark.parametrize(
    ("mutate", "field"),
    [(_wrong_bytes, "obs"), (_wrong_dtype, "actions"), (_nan_reward, "task_rewards"),
     (_schema, "schema_version"), (_wrong_shape, "amp_obs")],
)  # fmt: skip
def test_malformed_fragments_get_invalid_argument(
    mutate: Callable[[fragment_pb2.TrajectoryFragment], None], field: str
) -> None:
    service = _service({"service.status_port": -1})
    with serving(service, ("a0", "h", M, "i0")) as client:
        bad = _msg(1)
        mutate(bad)
        with pytest.raises(grpc.RpcError) as info:
            list(client.stub.StreamFragments(iter([_msg(0), bad])))
        assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT
        assert f"'{field}'" in (info.value.details() or "")
        status = service.status()
        assert status["fragments"]["rejected"] == 1 and status["fragments"]["fragments_accepted"] == 1
        assert status["actors"][0]["rejects"] == 1


def test_rate_limit_per_actor() -> None:
    service = _service(
        {"service.max_fragments_per_second_per_actor": 1.0, "service.status_port": -1}
    )  # burst of 2, then 1/s
    client = LearnerClient(service.grpc_address)
    client.register("a0", "h", M, "i0")
    with pytest.raises(grpc.RpcError) as info:
        list(client.stub.StreamFragments(iter([_msg(i) for i in range(6)])))
    assert info.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
    status = service.status()
    assert status["fragments"]["fragments_accepted"] == 2 and status["fragments"]["rate_limited"] == 1
    client.register("b0", "h", M, "i0")  # another actor has its own budget
    other = encode_fragment(synthetic_fragment(np.random.default_rng(0), actor_id="b0", incarnation="i0",
                                               steps=T, envs=M, obs_dim=OBS, amp_dim=AMP))  # fmt: skip
    acks = list(client.stub.StreamFragments(iter([other])))
    assert len(acks) == 1 and acks[0].actor_id == "b0"
    client.close()
    service.stop()

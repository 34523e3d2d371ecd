"""Fragment streaming through a real gRPC server on loopback: ordering, credit backpressure, duplicates,
staleness, registration, bad fragments that do not disturb the learner, and resend across a learner restart."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import grpc
import numpy as np
import pytest

from learner.service.server import LearnerService
from learner.service.synthetic import synthetic_fragment
from physhsi.fragment import Fragment
from tests.support.recording_core import RecordingCore
from tests.support.service_client import serving
from tests.support.service_options import service_options
from transport.client import LearnerClient, LearnerRejected
from transport.codec import encode_fragment

OBS, AMP, T, M = 10, 16, 4, 2


def _core(batch_samples: int = 10**9, keep: int = 1000) -> RecordingCore:
    return RecordingCore(OBS, batch_samples, keep=keep)


def _service(core: RecordingCore, sets: dict[str, object] | None = None) -> LearnerService:
    base: dict[str, object] = {"service.status_port": -1, "service.max_fragments_per_second_per_actor": 0.0}
    return LearnerService(core, service_options(OBS, AMP, {**base, **(sets or {})})).start()


def _frag(seq: int, version: int = 0, actor: str = "a0", inc: str = "i0") -> Fragment:
    rng = np.random.default_rng(seq)
    return synthetic_fragment(rng, actor_id=actor, incarnation=inc, seq=seq, policy_version=version,
                              steps=T, envs=M, obs_dim=OBS, amp_dim=AMP)  # fmt: skip


def _wait(pred: object, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def svc() -> Iterator[tuple[LearnerService, RecordingCore, LearnerClient]]:
    core = _core(batch_samples=3 * T * M)
    service = _service(core)
    with serving(service, ("a0", "host-a", M, "i0")) as client:
        yield service, core, client


def test_fragments_arrive_in_order_and_train(
    svc: tuple[LearnerService, RecordingCore, LearnerClient],
) -> None:
    service, core, client = svc
    stream = client.fragment_stream(max_unacked=2)
    sent = [_frag(i) for i in range(9)]
    for frag in sent:
        stream.send(frag, timeout=10)
    assert stream.flush(timeout=10)
    assert stream.results["ACK_RESULT_ACCEPTED"] == 9 and stream.max_in_flight <= 2
    assert _wait(lambda: len(core.fragments) == 9 and core.version == 3)
    assert [f.seq for f in core.fragments] == list(range(9))
    assert all(np.array_equal(a.obs, b.obs) and np.array_equal(a.timeouts, b.timeouts)
               for a, b in zip(sent, core.fragments, strict=True))  # fmt: skip
    assert _wait(lambda: service.hub.version == 3)
    status = service.status()
    assert status["samples"]["accepted"] == 9 * T * M and status["updates"] == 3
    stream.close()


class GatedCore(RecordingCore):
    """A RecordingCore whose ingest blocks until `gate` is set: a learner that cannot keep up."""

    def __init__(self) -> None:
        super().__init__(OBS, keep=1000)
        self.gate = threading.Event()

    def ingest(self, fragment: Fragment) -> bool:
        self.gate.wait()
        return super().ingest(fragment)


def test_backpressure_caps_unacked_fragments_at_k() -> None:
    core, k, queue_size, total = GatedCore(), 3, 2, 14
    sets: dict[str, object] = {
        "service.ingest_queue_fragments": queue_size,
        "actors.max_unacked_fragments": k,
    }
    service = _service(core, sets)
    with serving(service, ("a0", "h", M, "i0")) as client:
        stream = client.fragment_stream(max_unacked=k)
        sent: list[int] = []

        def produce() -> None:
            for i in range(total):
                stream.send(_frag(i), timeout=30)
                sent.append(i)

        producer = threading.Thread(target=produce)
        producer.start()
        # learner holds 1 (in ingest) + queue_size acked; then the client can have only k more in flight
        assert _wait(lambda: len(sent) == 1 + queue_size + k)
        time.sleep(0.5)  # the producer must stay blocked: no credit while the learner is stuck
        assert len(sent) == 1 + queue_size + k and stream.unacked == k and producer.is_alive()
        assert service.status()["queue"]["depth"] == queue_size
        core.gate.set()
        producer.join(timeout=30)
        assert stream.flush(timeout=30)
        assert stream.max_in_flight == k
        assert _wait(lambda: len(core.fragments) == total)
        assert [f.seq for f in core.fragments] == list(range(total))  # nothing lost, nothing reordered
        stream.close()


def test_duplicates_are_acked_but_ignored(svc: tuple[LearnerService, RecordingCore, LearnerClient]) -> None:
    service, core, client = svc
    stream = client.fragment_stream(max_unacked=4)
    for seq in (0, 1, 0, 1, 2):
        stream.send(encode_fragment(_frag(seq)), timeout=10)
        assert stream.flush(timeout=10)  # one at a time: the second copy of a seq is not pending twice
    assert stream.results == {"ACK_RESULT_ACCEPTED": 3, "ACK_RESULT_DUPLICATE": 2}
    assert _wait(lambda: [f.seq for f in core.fragments] == [0, 1, 2])
    assert service.status()["fragments"]["duplicates"] == 2
    stream.close()


def test_stale_and_future_versions_are_dropped_and_counted() -> None:
    core = _core()
    core.version = 10  # the learner is at version 10; max_policy_lag = 4
    service = _service(core, {"ppo.max_policy_lag": 4})
    with serving(service, ("a0", "h", M, "i0")) as client:
        stream = client.fragment_stream(max_unacked=1)
        for seq, version in enumerate((5, 6, 10, 11)):
            stream.send(_frag(seq, version), timeout=10)
        assert stream.flush(timeout=10)
        assert stream.results == {"ACK_RESULT_STALE": 2, "ACK_RESULT_ACCEPTED": 2}
        assert _wait(lambda: [f.policy_version for f in core.fragments] == [6, 10])
        status = service.status()
        assert status["fragments"]["stale_dropped"] == 2
        assert status["actors"][0]["stale_dropped"] == 2 and status["actors"][0]["policy_lag"] == 0
        stream.close()


def test_unregistered_actor_is_rejected(svc: tuple[LearnerService, RecordingCore, LearnerClient]) -> None:
    service, core, client = svc
    stream = client.fragment_stream(max_unacked=2)
    stream.send(_frag(0, actor="ghost"), timeout=10)
    with pytest.raises(LearnerRejected, match="'actor_id'") as info:
        stream.flush(timeout=10)
    # retryable in general (re-register), but this stream has no register hook to fix it with
    assert info.value.code == grpc.StatusCode.FAILED_PRECONDITION
    stream.close()
    other = client.fragment_stream(max_unacked=2)
    other.send(_frag(0, inc="old-incarnation"), timeout=10)
    with pytest.raises(LearnerRejected, match="'incarnation'"):
        other.flush(timeout=10)
    assert service.status()["fragments"]["rejected"] == 2 and core.fragments == []
    other.close()


def test_bad_fragment_keeps_learner_running(svc: tuple[LearnerService, RecordingCore, LearnerClient]) -> None:
    service, core, client = svc
    good = client.fragment_stream(max_unacked=2)
    good.send(_frag(0), timeout=10)
    assert good.flush(timeout=10)
    bad = encode_fragment(_frag(1))
    bad.task_rewards.data = np.full((T, M), np.nan, np.float32).tobytes()
    good.send(bad, timeout=10)
    with pytest.raises(LearnerRejected, match=r"'task_rewards'.*NaN"):
        good.flush(timeout=10)
    good.close()
    again = client.fragment_stream(max_unacked=2)
    again.send(_frag(1), timeout=10)  # the corrected fragment with the same seq is still welcome
    assert again.flush(timeout=10)
    assert _wait(lambda: [f.seq for f in core.fragments] == [0, 1])
    actor = service.status()["actors"][0]
    assert actor["rejects"] == 1 and "task_rewards" in actor["last_reject"]
    assert service.healthy()[0]
    again.close()


def test_resend_after_learner_restart_loses_nothing() -> None:
    core_a = _core()
    service_a = _service(core_a)
    port = service_a.grpc_port
    client = LearnerClient(service_a.grpc_address)
    client.register("a0", "h", M, "i0")
    stream = client.fragment_stream(max_unacked=2, register=("a0", "h", M, "i0"))
    for i in range(3):
        stream.send(_frag(i), timeout=10)
    assert stream.flush(timeout=10)
    service_a.stop()
    core_b = _core()
    service_b = _service(
        core_b, {"service.grpc_port": port}
    )  # a fresh learner on the same address, knowing nobody
    for i in range(3, 6):
        stream.send(_frag(i), timeout=20)
    assert stream.flush(timeout=20)
    assert [f.seq for f in core_a.fragments] == [0, 1, 2]
    assert _wait(lambda: [f.seq for f in core_b.fragments] == [3, 4, 5])
    assert stream.reconnects >= 1 and service_b.control.get("a0") is not None
    stream.close()
    client.close()
    service_b.stop()

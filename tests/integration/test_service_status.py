"""GET /status, /metrics (parsed with prometheus_client), /healthz, the GetStatus RPC and `physhsi status`."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from prometheus_client.parser import text_string_to_metric_families

from launch.cli.main import main
from learner.service.server import LearnerService
from learner.service.sink_learner import SinkCore
from learner.service.status.document import STATUS_SCHEMA_VERSION
from learner.service.synthetic import mlp_arrays, synthetic_fragment
from physhsi.fragment import Fragment
from tests.support.service_options import service_options
from transport.client import LearnerClient
from transport.codec import encode_fragment

OBS, AMP, T, M = 10, 16, 4, 2


def _get(url: str) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as resp:
            return int(resp.status), resp.read()
    except urllib.error.HTTPError as exc:
        return int(exc.code), exc.read()


class MetricsCore(SinkCore):
    """A SinkCore whose update reports the learner's metric names, so the status mapping is exercised."""

    def update(self) -> dict[str, float]:
        out = super().update()
        return {**out, "policy_loss": -0.25, "disc_loss": 0.5, "task_reward": 0.3, "style_reward": 0.7,
                "disc_agent_acc": 0.6, "disc_demo_acc": 0.8, "disc_agent_logit": -0.4, "disc_demo_logit": 0.9}  # fmt: skip


@pytest.fixture
def busy() -> Iterator[LearnerService]:
    core = MetricsCore(mlp_arrays(np.random.default_rng(0), OBS, (8,), 28), 2 * T * M)
    opts = service_options(
        OBS, AMP, {"service.max_fragments_per_second_per_actor": 0.0, "ppo.max_policy_lag": 100}
    )
    service = LearnerService(core, opts).start()
    client = LearnerClient(service.grpc_address)
    for actor in ("a0", "a1"):
        client.register(actor, f"host-{actor}", M, "i0")
    stream = client.fragment_stream(max_unacked=2)
    for seq in range(4):
        for actor in ("a0", "a1"):
            rng = np.random.default_rng(seq)
            frag = synthetic_fragment(rng, actor_id=actor, incarnation="i0", seq=seq, steps=T, envs=M,
                                      obs_dim=OBS, amp_dim=AMP)  # fmt: skip
            stream.send(encode_fragment(frag), timeout=10)
    bad = encode_fragment(Fragment(**{**vars(frag), "seq": 99}))
    bad.obs.data = b""
    stream.flush(timeout=10)
    stream.send(bad, timeout=10)  # one rejected fragment for a1
    with pytest.raises(Exception, match="'obs'"):
        stream.flush(timeout=10)
    stream.close()
    deadline = time.monotonic() + 10
    while service.status()["updates"] < 4:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    yield service
    client.close()
    service.stop()


def _status(service: LearnerService) -> dict[str, Any]:
    code, body = _get(f"http://{service.status_address}/status")
    assert code == 200
    return json.loads(body)


def test_status_document(busy: LearnerService) -> None:
    doc = _status(busy)
    assert doc["schema_version"] == STATUS_SCHEMA_VERSION and doc["weight_version"] == 4
    assert doc["samples"]["accepted"] == 8 * T * M and doc["samples"]["trained"] == 8 * T * M
    assert doc["samples"]["per_second_10s"] > 0 and doc["samples"]["per_second_60s"] > 0
    assert doc["fragments"]["rejected"] == 1 and doc["updates"] == 4
    assert doc["losses"] == {"policy_loss": -0.25, "disc_loss": 0.5}
    assert doc["rewards"] == {"task_mean": 0.3, "style_mean": 0.7}
    assert doc["discriminator"]["agent_accuracy"] == 0.6 and doc["discriminator"]["demo_logit"] == 0.9
    assert doc["queue"] == {"depth": 0, "capacity": 8} and doc["last_checkpoint"] is None
    rows = {a["id"]: a for a in doc["actors"]}
    assert set(rows) == {"a0", "a1"} and rows["a0"]["host"] == "host-a0" and rows["a0"]["envs"] == M
    assert rows["a1"]["rejects"] == 1 and rows["a0"]["rejects"] == 0
    assert rows["a0"]["policy_lag"] == 4 and rows["a0"]["stale"] is False  # collected with version 0
    assert rows["a0"]["samples_per_second"] > 0 and rows["a0"]["restarts"] == 0
    client = LearnerClient(busy.grpc_address)
    rpc = client.status()
    client.close()
    assert rpc["weight_version"] == doc["weight_version"] and len(rpc["actors"]) == 2


def test_metrics_parse_and_agree_with_status(busy: LearnerService) -> None:
    code, body = _get(f"http://{busy.status_address}/metrics")
    assert code == 200
    samples = {}
    for fam in text_string_to_metric_families(body.decode()):
        for s in fam.samples:
            samples[(s.name, tuple(sorted(s.labels.items())))] = s.value
    doc = _status(busy)
    assert samples[("physhsi_weight_version", ())] == doc["weight_version"]
    assert samples[("physhsi_samples_trained_total", ())] == doc["samples"]["trained"]
    assert samples[("physhsi_fragments_total", (("outcome", "rejected"),))] == 1
    assert samples[("physhsi_loss", (("name", "policy_loss"),))] == -0.25
    assert samples[("physhsi_actor_rejects", (("actor", "a1"),))] == 1
    assert samples[("physhsi_actors_registered", ())] == 2


def test_healthz_turns_503_when_the_training_loop_dies() -> None:
    class Broken(SinkCore):
        def update(self) -> dict[str, float]:
            raise RuntimeError("boom")

    service = LearnerService(Broken({"w": np.zeros(2, np.float32)}, 1), service_options(OBS, AMP)).start()
    assert _get(f"http://{service.status_address}/healthz")[0] == 200
    client = LearnerClient(service.grpc_address)
    client.register("a0", "h", M, "i0")
    stream = client.fragment_stream(max_unacked=1)
    stream.send(synthetic_fragment(np.random.default_rng(0), actor_id="a0", incarnation="i0", steps=T, envs=M,
                                   obs_dim=OBS, amp_dim=AMP), timeout=10)  # fmt: skip
    assert service.wait() is not None
    code, body = _get(f"http://{service.status_address}/healthz")
    assert code == 503 and b"boom" in body
    stream.close()
    client.close()
    service.stop()


def test_status_cli(busy: LearnerService, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["status", "--learner", busy.status_address, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["weight_version"] == 4
    assert main(["status", "--learner", busy.status_address]) == 0
    table = capsys.readouterr().out
    assert "weight version 4" in table and "host-a1" in table and "policy_lag" in table
    assert main(["status", "--learner", "127.0.0.1:1"]) == 2  # unreachable: one-line error, exit 2
    assert "cannot reach" in capsys.readouterr().err

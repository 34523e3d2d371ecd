"""Resuming a learner that died before its first checkpoint (issue 17, part A, bug 1), over real gRPC.

The first learner reaches weight version 9 (its run dir's `weights_version` says 9) and is stopped without
a checkpoint; the actor keeps its v9 policy. The learner restarted with resume must continue above 9, so
the actor's v9 fragments are accepted rather than dropped as "from the future" while /healthz says ok.
"""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from learner.service.core_factory import build_service, resolve_dims
from learner.service.synthetic import synthetic_fragment
from learner.service.version_mark import read_mark
from physhsi.config import Config, load_config
from physhsi.run.checkpoint_file import list_checkpoints
from protos.physhsi.v1 import fragment_pb2, learner_pb2
from transport.client import LearnerClient
from transport.codec import encode_fragment

T, M = 8, 2


def _config(repo_root: Path, run_dir: Path) -> Config:
    sets = [f"learner.run_dir={run_dir}", "ppo.batch_samples=16", "service.grpc_port=0",
            "service.status_port=0", "service.max_fragments_per_second_per_actor=0"]  # fmt: skip
    return load_config(repo_root / "configs" / "smoke.yaml", sets)


def _msg(cfg: Config, seq: int, version: int) -> fragment_pb2.TrajectoryFragment:
    obs, amp = resolve_dims(cfg)
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                              policy_version=version, steps=T, envs=M, obs_dim=obs, amp_dim=amp)  # fmt: skip
    return encode_fragment(frag)


def _run_to_version(cfg: Config, target: int) -> None:
    """Runs a transport-only learner until it published `target`, then stops it (no checkpoint)."""
    service = build_service(cfg, core="sink").start()
    client = LearnerClient(service.grpc_address)
    client.register("a0", "h", M, "i0")
    seq = 0
    while service.hub.version < target:  # one fragment = one update of the 16-sample batch
        version = service.hub.version
        acks = list(client.stub.StreamFragments(iter([_msg(cfg, seq, version)]), timeout=30))
        assert acks[0].result == learner_pb2.ACK_RESULT_ACCEPTED
        seq += 1
        deadline = time.monotonic() + 30
        while service.hub.version == version:
            assert time.monotonic() < deadline and service.loop.error is None
            time.sleep(0.01)
    client.close()
    service.stop(final_checkpoint=False)


@pytest.mark.parametrize("core", ["learner", "sink"])
def test_resume_without_checkpoint_continues_above_the_version_mark(
    repo_root: Path, tmp_path: Path, core: str
) -> None:
    cfg = _config(repo_root, tmp_path / "run")
    _run_to_version(cfg, 9)
    assert read_mark(tmp_path / "run") == 9 and list_checkpoints(tmp_path / "run") == []
    service = build_service(cfg, resume=True, core=core).start()
    try:
        assert service.hub.version > 9  # before the fix: 0, and every v9 fragment was "stale"
        client = LearnerClient(service.grpc_address)
        reply = client.register("a0", "h", M, "i0")  # the surviving actor re-registers
        assert reply.weight_version > 9
        acks = list(client.stub.StreamFragments(iter([_msg(cfg, 100, 9)]), timeout=30))
        assert acks[0].result == learner_pb2.ACK_RESULT_ACCEPTED and acks[0].learner_version > 9
        status = service.status()
        assert status["fragments"]["stale_dropped"] == 0 and status["fragments"]["fragments_accepted"] == 1
        url = f"http://{service.status_address}/healthz"
        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200 and "serving" in resp.read().decode()
        assert json.loads(client.stub.GetStatus(learner_pb2.StatusRequest()).json)["weight_version"] > 9
        client.close()
    finally:
        service.stop(final_checkpoint=False)
    assert read_mark(tmp_path / "run") > 9  # the mark only moves forward


def test_fresh_start_without_resume_keeps_version_zero(repo_root: Path, tmp_path: Path) -> None:
    cfg = _config(repo_root, tmp_path / "run")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "weights_version").write_text("9\n")
    service = build_service(cfg, resume=False, core="sink")
    assert service.core.version == 0  # a fresh run does not inherit; only --resume continues the mark

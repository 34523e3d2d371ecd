"""The service around the REAL learner core (`learner.learner.Learner`): streamed fragments train PPO + AMP,
new weights reach a gRPC subscriber and load into the actor's InferencePolicy, checkpoints are written."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from learner.learner import Learner
from learner.service.core_factory import checkpointer_for
from learner.service.server import LearnerService
from learner.service.synthetic import synthetic_fragment
from physhsi.config import load_config
from physhsi.models import InferencePolicy, PolicyState
from physhsi.run.checkpoint_file import list_checkpoints, read_checkpoint
from tests.support.service_options import service_options
from transport.client import LearnerClient

OBS, AMP, T, M = 12, 20, 8, 2


def _demo_sampler(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.standard_normal((n, AMP)).astype(np.float32) + 1.0  # demos differ from agent data


def test_real_learner_trains_from_the_stream(repo_root: Path, tmp_path: Path) -> None:
    cfg = load_config(repo_root / "configs" / "smoke.yaml", ["amp.demo_buffer_size=256"])
    core = Learner(cfg, OBS, AMP, _demo_sampler)
    sets = {"service.status_port": -1, "service.max_fragments_per_second_per_actor": 0.0,
            "learner.checkpoint_every_updates": 1}  # fmt: skip
    opts = service_options(OBS, AMP, sets, cfg=cfg)
    service = LearnerService(core, opts, checkpointer_for(core, tmp_path, keep=2)).start()
    client = LearnerClient(service.grpc_address)
    reply = client.register("a0", "h", M, "i0")
    weights = client.weights("a0")
    first = weights.poll(-1, timeout=10)
    assert first is not None and first.version == 0
    stream = client.fragment_stream(max_unacked=reply.max_unacked)
    version = 0
    for seq in range(3 * cfg.ppo.batch_samples // (T * M)):  # three batches of the smoke config
        frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                                  policy_version=version, steps=T, envs=M, obs_dim=OBS, amp_dim=AMP)  # fmt: skip
        stream.send(frag, timeout=60)
        snap = weights.poll(version, timeout=0.0)
        version = snap.version if snap is not None else version  # like an actor at a segment boundary
    assert stream.flush(timeout=60)
    deadline = time.monotonic() + 60
    while (service.status()["last_checkpoint"] or {}).get("update") != 3:  # trained, published, saved
        assert time.monotonic() < deadline and service.loop.error is None
        time.sleep(0.02)
    snap = weights.poll(2, timeout=10)
    assert snap is not None and snap.version == 3
    policy = InferencePolicy.from_state(PolicyState.from_arrays(snap.arrays))
    actions, logp = policy.act(np.zeros((M, OBS), np.float32), rng=np.random.default_rng(0))
    assert actions.shape == (M, 28) and np.all(np.isfinite(logp))
    changed = sorted(k for k, v in snap.arrays.items() if not np.array_equal(v, first.arrays[k]))
    # normalizer statistics come from the streamed observations (random actions leave PPO clipped: no step)
    assert "obs_norm.mean" in changed
    status = service.status()
    assert status["updates"] == 3 and status["samples"]["trained"] == 3 * cfg.ppo.batch_samples
    assert "policy_loss" in status["losses"] and status["discriminator"]["agent_accuracy"] is not None
    assert status["core"]["samples_trained"] == 3 * cfg.ppo.batch_samples
    ckpts = list_checkpoints(tmp_path)
    assert len(ckpts) == 2 and status["last_checkpoint"]["path"] == str(ckpts[-1])  # pruned to keep=2
    assert read_checkpoint(ckpts[-1])["learner"]["version"] == 3
    for close in (stream.close, weights.close, client.close):
        close()
    service.stop()

"""Admission is decided once, by the service's ingest pipeline: the staleness rule at submit and again as
the trainer dequeues (the learner may have updated meanwhile), and the options hold config sections."""

from __future__ import annotations

import numpy as np

from learner.service.control import ControlState
from learner.service.ingest import FragmentDims, IngestLimits, IngestPipeline
from learner.service.server import ServiceOptions
from learner.service.status.tracker import StatusTracker
from learner.service.synthetic import synthetic_fragment
from physhsi.config import Config, PPOConfig, ServiceConfig
from protos.physhsi.v1 import fragment_pb2, learner_pb2
from transport.codec import encode_fragment

OBS, AMP = 5, 6


def _pipeline(version: list[int], max_policy_lag: int = 2) -> tuple[IngestPipeline, StatusTracker]:
    control, tracker = ControlState(1, max_registered=4), StatusTracker()
    limits = IngestLimits(
        FragmentDims(OBS, AMP),
        ServiceConfig(max_fragments_per_second_per_actor=0.0),
        PPOConfig(max_policy_lag=max_policy_lag),
    )
    control.register("a0", "h", 2, "i0")
    return IngestPipeline(limits, control, tracker, lambda: version[0]), tracker


def _msg(seq: int, policy_version: int) -> fragment_pb2.TrajectoryFragment:
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                              policy_version=policy_version, steps=3, envs=2, obs_dim=OBS, amp_dim=AMP)  # fmt: skip
    return encode_fragment(frag)


def test_a_fragment_that_aged_in_the_queue_is_dropped_at_dequeue() -> None:
    version = [3]
    pipeline, tracker = _pipeline(version)
    assert pipeline.submit(_msg(0, 1), lambda: True) == learner_pb2.ACK_RESULT_ACCEPTED  # lag 2: admitted
    assert pipeline.submit(_msg(1, 3), lambda: True) == learner_pb2.ACK_RESULT_ACCEPTED
    assert pipeline.submit(_msg(2, 0), lambda: True) == learner_pb2.ACK_RESULT_STALE  # lag 3
    version[0] = 4  # the learner updated while both waited: the first is now 3 behind
    assert pipeline.get(0.1) is None
    frag = pipeline.get(0.1)
    assert frag is not None and frag.seq == 1
    totals = tracker.totals
    assert (totals.core_dropped, totals.stale_dropped, totals.fragments_accepted) == (1, 1, 2)


def test_options_hold_the_config_sections_not_copies() -> None:
    cfg = Config()
    opts = ServiceOptions.from_config(cfg, OBS, AMP)
    assert opts.service is cfg.service and opts.ppo is cfg.ppo and opts.actors is cfg.actors
    assert opts.learner is cfg.learner and opts.dims == FragmentDims(OBS, AMP, 28)
    assert opts.expire_after == 6.0 * cfg.actors.stale_after_seconds  # expire_after_seconds 0 = 6 x stale
    assert not {"max_policy_lag", "obs_dim", "bounds", "queue_size"} & set(vars(opts))

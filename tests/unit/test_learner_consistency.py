"""PPO consistency (issue 12): old log-probs recomputed at the learner, truncated importance weights for
stale fragments, the exploration-noise schedule, the KL-adaptive learning rate, the standing init."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from learner.learner import Learner, adapt_learning_rate, scheduled_log_std
from physhsi.humanoid import constants
from physhsi.models import InferencePolicy, gaussian_logp
from tests.support.learner_core import ACT, AMP, OBS, demo_sampler, make_fragment, new_learner, tiny_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_first_minibatch_ratio_is_one_even_when_the_normalizer_moves() -> None:
    learner = new_learner(tiny_config(epochs=1, minibatch_size=64))
    # Observations far from the initial normalizer stats: the update moves the normalizer a lot, so the
    # actor's log-probs (old stats) disagree with the learner's; the ratio must still start at exactly 1.
    frags = [make_fragment(learner, seq=i, seed=i) for i in range(2)]
    served = InferencePolicy.from_state(learner.policy_state())
    for f in frags:
        f.obs[:] = f.obs * 5.0 + 3.0
        with torch.no_grad():  # the actor's log-probs of its actions for these observations
            mean = served.net(torch.from_numpy(f.obs[:-1]))
            f.logp[:] = gaussian_logp(torch.from_numpy(f.actions), mean, served.net.log_std).numpy()
        learner.ingest(f)
    metrics = learner.update()
    assert metrics["clip_fraction_first"] == 0.0
    # On-policy data keeps unit importance weights: they compare the policy as served, not as renormalized.
    assert metrics["is_weight_mean"] == pytest.approx(1.0, abs=1e-5)


def test_stale_fragments_are_down_weighted_never_up() -> None:
    learner = new_learner(tiny_config(learning_rate=3e-3, kl_target=0.0))
    stale = make_fragment(learner, seq=0, seed=0, actor="slow")  # acted by version 0
    for i in range(1, 3):
        learner.ingest(make_fragment(learner, seq=i, seed=i))
    learner.update()  # now version 1: the policy moved
    learner.ingest(stale)
    learner.ingest(make_fragment(learner, seq=3, seed=3))
    metrics = learner.update()
    assert metrics["policy_lag"] == pytest.approx(0.5)
    assert 0.0 < metrics["is_weight_mean"] < 0.999


def test_log_std_schedule_is_linear_then_flat() -> None:
    cfg = tiny_config(action_log_std=-4.0, action_log_std_final=-3.0, action_std_warmup_samples=100)
    assert scheduled_log_std(cfg, 0) == pytest.approx(-4.0)
    assert scheduled_log_std(cfg, 50) == pytest.approx(-3.5)
    assert scheduled_log_std(cfg, 10_000) == pytest.approx(-3.0)
    learner = new_learner(cfg)
    learner.counters["samples_trained"] = 50
    for i in range(2):
        learner.ingest(make_fragment(learner, seq=i, seed=i))
    assert learner.update()["action_std"] == pytest.approx(math.exp(-3.5), rel=1e-5)


def test_kl_adaptive_learning_rate_moves_the_right_way_within_bounds() -> None:
    cfg = tiny_config(kl_target=0.01, min_learning_rate=1e-5, max_learning_rate=1e-3)
    assert adapt_learning_rate(cfg, 1e-4, 0.05) < 1e-4
    assert adapt_learning_rate(cfg, 1e-4, 0.001) > 1e-4
    assert adapt_learning_rate(cfg, 1e-4, 0.01) == 1e-4
    assert adapt_learning_rate(cfg, 1e-5, 1.0) == pytest.approx(1e-5)
    assert adapt_learning_rate(tiny_config(kl_target=0.0), 1e-4, 1.0) == 1e-4


def test_learned_std_is_a_trained_parameter() -> None:
    learner = new_learner(tiny_config(learn_action_std=True, action_log_std=0.0))
    assert any(p is learner.nets.policy.log_std for p in learner.nets.parameters())
    before = learner.nets.policy.log_std.detach().clone()
    for i in range(2):
        learner.ingest(make_fragment(learner, seq=i, seed=i))
    learner.update()
    assert not torch.equal(before, learner.nets.policy.log_std.detach())


def test_humanoid_policy_starts_at_the_standing_action() -> None:
    learner = Learner(tiny_config(), OBS, AMP, demo_sampler, action_dim=constants.NUM_DOFS)
    mean = learner.nets.policy(torch.randn(64, OBS)).detach().numpy()
    np.testing.assert_allclose(mean, np.tile(constants.standing_action(), (64, 1)), atol=0.05)
    other = Learner(tiny_config(), OBS, AMP, demo_sampler, action_dim=ACT)  # not the humanoid: plain init
    assert float(other.nets.policy.net[-1].weight.detach().abs().max()) > 0.05

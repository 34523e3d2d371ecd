"""Behaviour cloning of the policy mean (learner/bc.py) on a small synthetic regression."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from learner.bc import fit_policy_mean
from physhsi.models import PolicyNet


def _data(n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    obs = rng.normal(3.0, 5.0, (n, 6)).astype(np.float32)  # far from unit scale: the normalizer matters
    w = rng.normal(0, 0.1, (6, 2))
    return obs, np.tanh((obs - 3.0) / 5.0 @ w).astype(np.float32)


def test_fit_reduces_the_error_and_leaves_the_std_alone() -> None:
    torch.manual_seed(0)
    obs, act = _data()
    policy = PolicyNet(6, 2, (32, 32), -3.5, learn_std=True)
    before = policy.log_std.detach().clone()
    losses = fit_policy_mean(policy, obs, act, epochs=40, lr=3e-3, batch=256)
    assert len(losses) == 40 and losses[-1] < 0.05 * losses[0]
    assert torch.equal(policy.log_std.detach(), before)
    np.testing.assert_allclose(policy.obs_norm.mean.numpy(), obs.mean(0), rtol=1e-3, atol=1e-3)


def test_mismatched_or_empty_data_is_an_error() -> None:
    obs, act = _data(10)
    with pytest.raises(ValueError, match="10 observations for 9 actions"):
        fit_policy_mean(PolicyNet(6, 2, (8,), -3.0), obs, act[:9])
    with pytest.raises(ValueError, match="0 observations"):
        fit_policy_mean(PolicyNet(6, 2, (8,), -3.0), obs[:0], act[:0])

"""GAE against an obviously-correct per-env Python loop, including timeouts vs terminations."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from learner.gae import compute_gae


def naive_gae(rewards, values, terms, touts, tvals, gamma, lam):
    """Per-env backward loop written from the definition (no vectorization)."""
    t_len, m = rewards.shape
    adv = np.zeros((t_len, m))
    for env in range(m):
        running = 0.0
        for t in reversed(range(t_len)):
            if terms[t, env]:
                delta = rewards[t, env] - values[t, env]
                running = delta
            elif touts[t, env]:
                delta = rewards[t, env] + gamma * tvals[t, env] - values[t, env]
                running = delta
            else:
                delta = rewards[t, env] + gamma * values[t + 1, env] - values[t, env]
                running = delta + gamma * lam * running
            adv[t, env] = running
    return adv, adv + values[:-1]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gae_matches_naive_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t_len, m = 17, 5
    rewards = rng.normal(size=(t_len, m))
    values = rng.normal(size=(t_len + 1, m))
    u = rng.random((t_len, m))
    terms, touts = u < 0.1, (u >= 0.1) & (u < 0.2)
    tvals = rng.normal(size=(t_len, m))
    ref_adv, ref_ret = naive_gae(rewards, values, terms, touts, tvals, 0.97, 0.9)
    tr, tv, tterm, ttout, ttv = (torch.tensor(x) for x in (rewards, values, terms, touts, tvals))
    adv, ret = compute_gae(tr, tv, tterm, ttout, ttv, gamma=0.97, lam=0.9)
    np.testing.assert_allclose(adv.numpy(), ref_adv, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ret.numpy(), ref_ret, rtol=1e-10, atol=1e-10)
    assert terms.any() and touts.any()


def test_timeout_bootstraps_and_termination_does_not() -> None:
    # One step, reward 1, V(s0)=0, V(obs[1])=10 (next episode's start: must never be used when done).
    rewards = torch.tensor([[1.0, 1.0, 1.0]])
    values = torch.tensor([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]])
    terms = torch.tensor([[True, False, False]])
    touts = torch.tensor([[False, True, False]])
    tvals = torch.tensor([[5.0, 5.0, 5.0]])
    adv, ret = compute_gae(rewards, values, terms, touts, tvals, gamma=0.5, lam=1.0)
    # termination: 1 ; timeout: 1 + 0.5 * V(final)=5 -> 3.5 ; running: 1 + 0.5 * 10 = 6
    np.testing.assert_allclose(ret.numpy(), [[1.0, 3.5, 6.0]])
    np.testing.assert_allclose(adv.numpy(), [[1.0, 3.5, 6.0]])


def test_done_cuts_the_advantage_chain() -> None:
    # Step 0 ends an episode; step 1 has a huge advantage that must not leak into step 0.
    rewards = torch.tensor([[0.0], [100.0]])
    values = torch.zeros(3, 1)
    for flag in ("term", "tout"):
        terms = torch.tensor([[flag == "term"], [False]])
        touts = torch.tensor([[flag == "tout"], [False]])
        adv, _ = compute_gae(rewards, values, terms, touts, torch.zeros(2, 1), gamma=0.99, lam=0.95)
        assert adv[0, 0].item() == 0.0
        assert adv[1, 0].item() == 100.0

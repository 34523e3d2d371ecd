"""Discriminator losses, style reward, PPO loss pieces and the replay buffer (pure functions)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from learner.amp import (
    disc_accuracy,
    disc_bce_loss,
    gradient_penalty,
    mixed_reward,
    squared_weights,
    style_reward,
    total_reward,
)
from learner.ppo import bounds_loss, normalize_advantages, ppo_clip_loss
from learner.replay import SampleBuffer
from physhsi.config import AMPConfig
from physhsi.errors import DataError


def test_gradient_penalty_of_linear_discriminator_is_squared_weight_norm() -> None:
    gen = torch.Generator().manual_seed(0)
    w = torch.randn(6, generator=gen, dtype=torch.float64, requires_grad=True)
    x = torch.randn(32, 6, generator=gen, dtype=torch.float64, requires_grad=True)
    gp = gradient_penalty(x @ w + 0.3, x)
    assert gp.item() == pytest.approx(float(w.detach().square().sum()), rel=1e-12)
    # The penalty stays differentiable: d||w||^2 / dw = 2w.
    (grad_w,) = torch.autograd.grad(gp, w)
    np.testing.assert_allclose(grad_w.numpy(), 2 * w.detach().numpy(), rtol=1e-12)


def test_gradient_penalty_of_quadratic_discriminator() -> None:
    gen = torch.Generator().manual_seed(1)
    a = torch.randn(4, 4, generator=gen, dtype=torch.float64)
    a = a + a.T  # symmetric: grad of 0.5 x^T A x is A x
    x = torch.randn(50, 4, generator=gen, dtype=torch.float64, requires_grad=True)
    logits = 0.5 * torch.einsum("ni,ij,nj->n", x, a, x)
    expected = (x.detach() @ a).square().sum(-1).mean()
    assert gradient_penalty(logits, x).item() == pytest.approx(expected.item(), rel=1e-12)


def test_style_reward_formula_and_clamp() -> None:
    logits = torch.tensor([-3.0, 0.0, 2.0, 50.0])
    r = style_reward(logits, scale=2.0)
    prob = torch.sigmoid(logits[:3])
    np.testing.assert_allclose(r[:3].numpy(), (-torch.log(1 - prob) * 2).numpy(), rtol=1e-6)
    assert r[3].item() == pytest.approx(-math.log(1e-4) * 2.0, rel=1e-6)  # clamped
    assert torch.all(r[1:] > r[:-1])  # more demo-like -> more reward


def test_bce_and_accuracy() -> None:
    demo = torch.tensor([2.0, -1.0, 3.0, 1.0])
    agent = torch.tensor([-2.0, 0.5])
    expected = 0.5 * (-torch.log(torch.sigmoid(demo)).mean() - torch.log(1 - torch.sigmoid(agent)).mean())
    assert disc_bce_loss(demo, agent).item() == pytest.approx(expected.item(), rel=1e-6)
    assert disc_accuracy(demo, agent) == (0.75, 0.5)


def test_squared_weights_skips_biases() -> None:
    layer = torch.nn.Linear(3, 2)
    assert squared_weights([layer, torch.nn.ReLU()]).item() == pytest.approx(
        float(layer.weight.detach().square().sum()), rel=1e-6
    )


def test_ppo_clip_loss_clips_only_beyond_ratio_bounds() -> None:
    behaviour = torch.zeros(3)
    logp = torch.log(torch.tensor([1.0, 1.5, 0.5]))
    adv = torch.tensor([1.0, 1.0, -1.0])
    out = ppo_clip_loss(logp, behaviour, adv, clip=0.2)
    # ratios 1, 1.5 (adv>0 -> clipped to 1.2), 0.5 (adv<0 -> clipped at 0.8: min(-0.5,-0.8) = -0.8)
    assert out.loss.item() == pytest.approx(-(1.0 + 1.2 - 0.8) / 3, rel=1e-6)
    assert out.clip_fraction.item() == pytest.approx(2 / 3)


def test_bounds_loss_zero_inside_box() -> None:
    assert bounds_loss(torch.tensor([[0.9, -1.0, 0.0]])).item() == 0.0
    assert bounds_loss(torch.tensor([[1.5, -2.0], [0.0, 0.0]])).item() == pytest.approx((0.25 + 1.0) / 2)


def test_normalize_advantages() -> None:
    adv = normalize_advantages(torch.tensor([1.0, 2.0, 3.0, 10.0]))
    assert adv.mean().abs().item() < 1e-6 and adv.std().item() == pytest.approx(1.0, rel=1e-5)


def test_replay_fills_then_keeps_with_probability() -> None:
    rng = np.random.default_rng(0)
    buf = SampleBuffer(capacity=100, dim=2, keep_prob=0.05)
    assert len(buf.sample(5, rng)) == 0
    assert buf.store(torch.ones(60, 2), rng) == 60
    kept = buf.store(torch.full((1040, 2), 2.0), rng)  # 40 fill the buffer, ~50 of 1000 kept after
    assert len(buf) == 100
    assert 40 + 30 < kept < 40 + 70
    # The survivors overwrite the oldest slots first (ring from slot 0): exactly that many 1-rows go.
    assert int((buf.data[:, 0] == 1.0).sum()) == 60 - (kept - 40)
    sample = buf.sample(1000, rng)
    assert sample.shape == (1000, 2)


def test_fifo_buffer_overwrites_oldest_and_round_trips() -> None:
    rng = np.random.default_rng(0)
    buf = SampleBuffer(capacity=4, dim=1, keep_prob=1.0)
    buf.store(torch.arange(6.0).reshape(6, 1), rng)
    assert sorted(buf.data[:, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]
    other = SampleBuffer(capacity=4, dim=1, keep_prob=1.0)
    other.load_state_dict(buf.state_dict())
    buf.store(torch.tensor([[9.0]]), rng)
    other.store(torch.tensor([[9.0]]), rng)
    assert torch.equal(buf.data, other.data)
    with pytest.raises(DataError):
        SampleBuffer(capacity=4, dim=3, keep_prob=1.0).load_state_dict(buf.state_dict())


def test_alive_bonus_makes_falling_cost_return() -> None:
    """A lean-and-fall episode that out-earns standing on style alone (0.6/step for 89 steps vs 0.24 for
    300, issue 12's measurement) loses once an alive bonus of 0.25 is paid per step."""
    from learner.gae import compute_gae

    def start_return(style_per_step: float, steps: int, bonus: float) -> float:
        style = torch.full((steps, 1), style_per_step)
        rewards = total_reward(torch.zeros_like(style), style, 0.5, 0.5, bonus)
        values = torch.zeros(steps + 1, 1)
        term = torch.zeros(steps, 1, dtype=torch.bool)
        term[-1] = steps < 300  # the short episode ends in a fall
        timeouts = torch.zeros_like(term)
        _, ret = compute_gae(rewards, values, term, timeouts, torch.zeros(steps, 1), 0.99, 1.0)
        return float(ret[0, 0])

    assert start_return(0.6, 89, 0.0) > start_return(0.24, 300, 0.0)
    assert start_return(0.6, 89, 0.25) < start_return(0.24, 300, 0.25)
    assert total_reward(torch.ones(2), torch.ones(2), 0.5, 0.5, 0.0).tolist() == [1.0, 1.0]


def test_mixed_reward_is_total_reward_under_the_config_weights() -> None:
    amp = AMPConfig(task_reward_weight=0.3, style_reward_weight=0.7, alive_bonus=0.1)
    task, style = torch.tensor([1.0, 2.0]), torch.tensor([0.5, 0.0])
    expected = total_reward(task, style, 0.3, 0.7, 0.1)
    assert torch.equal(mixed_reward(task, style, amp), expected)

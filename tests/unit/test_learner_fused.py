"""The fused learner forwards (learner/fused.py) equal the separate forwards they replace: policy mean,
log-prob and value from one shared normalization; discriminator logits, gradient penalty and the whole
discriminator loss from one forward over [demo; agent] with the demo rows' input gradient taken by hand;
and the parameter gradients of the losses built on them (the penalty's double backward included)."""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from learner.amp import disc_bce_loss, gradient_penalty, squared_weights
from learner.fused import disc_logits_and_input_grad, disc_loss, policy_value
from physhsi.config import AMPConfig
from physhsi.models import Networks, gaussian_logp

OBS, AMP, ACT = 7, 5, 3

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def tiny_networks(seed: int, policy_hidden: list[int], value_hidden: list[int]) -> Networks:
    """Returns float64 Networks (tight tolerances) with non-trivial normalizer statistics."""
    torch.manual_seed(seed)
    nets = Networks(
        OBS,
        AMP,
        ACT,
        policy_hidden=policy_hidden,
        value_hidden=value_hidden,
        disc_hidden=[16, 12],
        action_log_std=-0.5,
    ).double()
    nets.policy.obs_norm.update(torch.randn(64, OBS, dtype=torch.float64) * 2.0 + 1.0)
    nets.amp_norm.update(torch.randn(64, AMP, dtype=torch.float64) * 3.0 - 1.0)
    return nets


def grads(loss: torch.Tensor, params: list[nn.Parameter]) -> list[torch.Tensor]:
    """Returns d loss / d p for every p in params (each must take part in `loss`)."""
    return list(torch.autograd.grad(loss, params, allow_unused=False))


@pytest.mark.parametrize(("policy_hidden", "value_hidden"), [([16, 8], [16, 8]), ([16, 8], [12]), ([], [9])])
def test_policy_value_equals_the_separate_forwards(policy_hidden: list[int], value_hidden: list[int]) -> None:
    nets = tiny_networks(0, policy_hidden, value_hidden)
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(40, OBS, generator=gen, dtype=torch.float64) * 4.0  # some rows hit the +-5 clip
    actions = torch.randn(40, ACT, generator=gen, dtype=torch.float64)
    target = torch.randn(40, generator=gen, dtype=torch.float64)
    mean, value = policy_value(nets, obs)
    ref_mean, ref_value = nets.policy(obs), nets.value_normalized(obs)
    torch.testing.assert_close(mean, ref_mean, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(value, ref_value, rtol=1e-12, atol=1e-12)
    logp = gaussian_logp(actions, mean, nets.policy.log_std)
    ref_logp = gaussian_logp(actions, ref_mean, nets.policy.log_std)
    torch.testing.assert_close(logp, ref_logp, rtol=1e-12, atol=1e-12)
    params = list(nets.policy.net.parameters()) + list(nets.value_net.parameters())
    fused = grads(-logp.mean() + (value - target).square().mean(), params)
    ref = grads(-ref_logp.mean() + (ref_value - target).square().mean(), params)
    for a, b in zip(fused, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_float32_policy_value_is_within_float_tolerance() -> None:
    nets = tiny_networks(2, [16, 8], [16, 8]).float()
    obs = torch.randn(33, OBS, generator=torch.Generator().manual_seed(3))
    mean, value = policy_value(nets, obs)
    torch.testing.assert_close(mean, nets.policy(obs), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(value, nets.value_normalized(obs), rtol=1e-5, atol=1e-6)


def test_fused_discriminator_equals_separate_passes_and_gradient_penalty() -> None:
    nets = tiny_networks(4, [8], [8])
    gen = torch.Generator().manual_seed(5)
    demo_raw = torch.randn(24, AMP, generator=gen, dtype=torch.float64) + 1.0
    agent_raw = torch.randn(48, AMP, generator=gen, dtype=torch.float64)  # agent + replay rows
    # Reference: the learner's former code, one pass per source, penalty by autograd on the demo input.
    demo = nets.amp_norm.normalize(demo_raw).requires_grad_(True)
    ref_demo_logits = nets.disc_logits_normalized(demo)
    ref_agent_logits = nets.disc_logits_normalized(nets.amp_norm.normalize(agent_raw))
    ref_gp = gradient_penalty(ref_demo_logits, demo)
    ref_loss = disc_bce_loss(ref_demo_logits, ref_agent_logits) + 5.0 * ref_gp
    x = nets.amp_norm.normalize(torch.cat([demo_raw, agent_raw]))
    logits, demo_grad = disc_logits_and_input_grad(nets.disc, x, len(demo_raw))
    gp = demo_grad.square().sum(-1).mean()
    loss = disc_bce_loss(logits[:24], logits[24:]) + 5.0 * gp
    torch.testing.assert_close(logits[:24], ref_demo_logits, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(logits[24:], ref_agent_logits, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(gp, ref_gp, rtol=1e-12, atol=1e-12)
    assert gp.item() > 0.0
    params = list(nets.disc.parameters())
    for a, b in zip(grads(loss, params), grads(ref_loss, params), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_disc_loss_equals_the_per_source_loss_with_its_regularizers() -> None:
    nets = tiny_networks(6, [8], [8])
    amp = AMPConfig()
    gen = torch.Generator().manual_seed(7)
    demo_raw = torch.randn(16, AMP, generator=gen, dtype=torch.float64) + 0.5
    agent_raw = torch.randn(32, AMP, generator=gen, dtype=torch.float64)
    demo = nets.amp_norm.normalize(demo_raw).requires_grad_(True)
    demo_logits = nets.disc_logits_normalized(demo)
    agent_logits = nets.disc_logits_normalized(nets.amp_norm.normalize(agent_raw))
    ref_gp = gradient_penalty(demo_logits, demo)
    ref = (
        disc_bce_loss(demo_logits, agent_logits)
        + amp.disc_grad_penalty * ref_gp
        + amp.disc_logit_reg * squared_weights([nets.disc_logit_layer()])
        + amp.disc_weight_decay * squared_weights(nets.disc)
    )
    total, stats = disc_loss(nets, amp, demo_raw, agent_raw)
    torch.testing.assert_close(total, ref, rtol=1e-12, atol=1e-12)
    assert stats["disc_grad_penalty"] == pytest.approx(ref_gp.item(), rel=1e-12)
    assert stats["disc_demo_logit"] == pytest.approx(demo_logits.mean().item(), rel=1e-12)
    assert stats["disc_agent_logit"] == pytest.approx(agent_logits.mean().item(), rel=1e-12)
    params = list(nets.disc.parameters())
    for a, b in zip(grads(total, params), grads(ref, params), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_a_discriminator_without_hidden_layers_has_its_weight_as_input_gradient() -> None:
    linear = nn.Linear(AMP, 1).double()
    x = torch.randn(6, AMP, dtype=torch.float64)
    logits, grad = disc_logits_and_input_grad(nn.Sequential(linear), x, 4)
    torch.testing.assert_close(logits, linear(x).squeeze(-1))
    torch.testing.assert_close(grad, linear.weight.expand(4, -1))


@pytest.mark.parametrize(
    "net",
    [
        nn.Sequential(nn.Linear(AMP, 8), nn.Tanh(), nn.Linear(8, 1)),
        nn.Sequential(nn.Linear(AMP, 8), nn.ReLU()),
        nn.Sequential(nn.Linear(AMP, 8), nn.ReLU(), nn.LayerNorm(8), nn.ReLU(), nn.Linear(8, 1)),
    ],
)
def test_anything_but_a_relu_mlp_is_refused(net: nn.Module) -> None:
    with pytest.raises(TypeError, match="mlp"):
        disc_logits_and_input_grad(net, torch.zeros(2, AMP), 1)


def test_a_checkpoint_of_the_unfused_optimizer_resumes_with_the_fused_one() -> None:
    from tests.support.learner_core import new_learner, train

    learner = new_learner()
    train(learner, 1)
    state = learner.state_dict()
    # Checkpoints written before the fused Adam kernel hold groups with fused=None (the per-tensor loop).
    old = {
        **state["optimizer"],
        "param_groups": [{**g, "fused": None} for g in state["optimizer"]["param_groups"]],
    }
    resumed = {}
    for name, opt_state in (("new", state["optimizer"]), ("old", old)):
        resumed[name] = new_learner()
        resumed[name].load_state_dict(copy.deepcopy({**state, "optimizer": opt_state}))  # no shared tensors
        assert all(group["fused"] for group in resumed[name].optimizer.param_groups)
    a, b = train(resumed["new"], 1, seq0=2)[0], train(resumed["old"], 1, seq0=2)[0]
    assert a == b
    for p, q in zip(resumed["new"].nets.parameters(), resumed["old"].nets.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=0)

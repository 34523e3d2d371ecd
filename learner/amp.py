"""AMP discriminator losses and the style reward (pure tensor functions).

Loss (method.md section 4, paper eq. 3-5): 0.5 * (BCE(demo, 1) + BCE(agent, 0)) + w_gp * E||dD/dx_demo||^2
+ logit_reg * ||W_logit||^2 + weight_decay * sum ||W||^2. The gradient is taken w.r.t. the *normalized*
discriminator input, i.e. the network's actual input.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
import torch.nn.functional as F
from torch import nn

from physhsi.config import AMPConfig

MIN_ONE_MINUS_PROB = 1e-4


def style_reward(logits: torch.Tensor, scale: float) -> torch.Tensor:
    """Returns r_S = -log(max(1 - sigmoid(D), 1e-4)) * scale [N] for discriminator logits [N]."""
    prob = torch.sigmoid(logits)
    return -torch.log(torch.clamp(1.0 - prob, min=MIN_ONE_MINUS_PROB)) * scale


def total_reward(
    task: torch.Tensor, style: torch.Tensor, task_weight: float, style_weight: float, alive_bonus: float
) -> torch.Tensor:
    """Returns r = w_G r_G + w_S r_S + alive_bonus per step (same shape as `task` and `style`).

    The alive bonus is paid on every step, the failing one included, so an early termination forfeits
    the discounted bonuses that would have followed: an implicit fall penalty of about b / (1 - gamma).
    """
    return task_weight * task + style_weight * style + alive_bonus


def mixed_reward(task: torch.Tensor, style: torch.Tensor, amp: AMPConfig) -> torch.Tensor:
    """Returns the training reward of goal rewards `task` and style rewards `style` under `amp`'s mix.

    `total_reward` with `amp.task_reward_weight`, `amp.style_reward_weight` and `amp.alive_bonus`: the one
    place the batch (GAE) and the update's reported `reward` take the mix from.
    """
    return total_reward(task, style, amp.task_reward_weight, amp.style_reward_weight, amp.alive_bonus)


def disc_bce_loss(demo_logits: torch.Tensor, agent_logits: torch.Tensor) -> torch.Tensor:
    """Returns 0.5 * (BCE(demo logits [Nd], 1) + BCE(agent logits [Na], 0)) as a scalar."""
    demo = F.binary_cross_entropy_with_logits(demo_logits, torch.ones_like(demo_logits))
    agent = F.binary_cross_entropy_with_logits(agent_logits, torch.zeros_like(agent_logits))
    return 0.5 * (demo + agent)


def gradient_penalty(logits: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """Returns E_n ||d logits_n / d inputs_n||^2 (scalar) for logits [N] computed from inputs [N, D].

    `inputs` must require grad; the graph is kept so the penalty itself can be back-propagated.
    """
    (grad,) = torch.autograd.grad(logits.sum(), inputs, create_graph=True)
    return grad.square().sum(-1).mean()


def squared_weights(layers: Iterable[nn.Module]) -> torch.Tensor:
    """Returns the sum of squared weights (not biases) of the Linear layers among `layers`."""
    total = torch.zeros(())
    for layer in layers:
        if isinstance(layer, nn.Linear):
            total = total.to(layer.weight.device) + layer.weight.square().sum()
    return total


def disc_accuracy(demo_logits: torch.Tensor, agent_logits: torch.Tensor) -> tuple[float, float]:
    """Returns (fraction of demo logits > 0, fraction of agent logits < 0)."""
    demo_acc = float((demo_logits > 0).float().mean()) if demo_logits.numel() else 0.0
    agent_acc = float((agent_logits < 0).float().mean()) if agent_logits.numel() else 0.0
    return demo_acc, agent_acc

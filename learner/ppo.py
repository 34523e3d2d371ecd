"""PPO losses: clipped surrogate, value regression, soft action bounds (pure tensor functions)."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PolicyLoss:
    """The clipped surrogate loss and its diagnostics (all scalar tensors)."""

    loss: torch.Tensor
    clip_fraction: torch.Tensor
    approx_kl: torch.Tensor


def normalize_advantages(adv: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Returns `adv` [N] shifted/scaled to zero mean, unit std (unchanged when N < 2)."""
    if adv.numel() < 2:
        return adv
    return (adv - adv.mean()) / (adv.std() + eps)


def ppo_clip_loss(
    logp: torch.Tensor, old_logp: torch.Tensor, advantages: torch.Tensor, clip: float
) -> PolicyLoss:
    """Returns the PPO clipped surrogate (to minimize) for logp, old_logp, advantages [N].

    `old_logp` is the log-probability under the policy before this update, recomputed by the learner
    with the same normalizer as `logp`, so the ratio exp(logp - old_logp) is exactly 1 at the first
    minibatch. (Off-policy correction for stale fragments is a separate truncated weight on `advantages`.)
    """
    log_ratio = logp - old_logp
    ratio = torch.exp(log_ratio)
    unclipped = ratio * advantages
    clipped = torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * advantages
    loss = -torch.min(unclipped, clipped).mean()
    with torch.no_grad():
        clip_fraction = ((ratio - 1.0).abs() > clip).float().mean()
        approx_kl = ((ratio - 1.0) - log_ratio).mean()  # the low-variance k3 estimator
    return PolicyLoss(loss, clip_fraction, approx_kl)


def value_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Returns mean squared error between value predictions and targets [N] (both normalized units)."""
    return (pred - target).square().mean()


def bounds_loss(mean: torch.Tensor, bound: float = 1.0) -> torch.Tensor:
    """Returns the soft bound penalty on action means [N, A]: mean over N of sum over A of the squared
    excess beyond +-bound (zero inside the box)."""
    upper = torch.clamp(mean - bound, min=0.0).square()
    lower = torch.clamp(mean + bound, max=0.0).square()
    return (upper + lower).sum(-1).mean()

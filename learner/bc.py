"""Behaviour cloning of the policy mean (pure torch): the warm start of `ppo.bc_starts`.

Fits the Gaussian policy's mean to action labels by mean squared error, after seeding the policy's
observation normalizer with the cloned observations; the log-std is left alone. The labels come from
`physhsi.envs.imitation_data.tracking_pairs` (the next mocap pose as the PD target).
"""

from __future__ import annotations

import numpy as np
import torch

from physhsi.models import PolicyNet


def fit_policy_mean(
    policy: PolicyNet,
    obs: np.ndarray,
    actions: np.ndarray,
    *,
    epochs: int = 60,
    lr: float = 1e-3,
    batch: int = 512,
    seed: int = 0,
) -> list[float]:
    """Returns the mean squared error (normalized action units^2) of each epoch while fitting
    `policy(obs [N, Do]) -> actions [N, A]` in place (Adam, shuffled minibatches of `batch`)."""
    if len(obs) != len(actions) or len(obs) == 0:
        raise ValueError(f"behaviour cloning: {len(obs)} observations for {len(actions)} actions")
    device = next(policy.parameters()).device
    x = torch.as_tensor(obs, dtype=torch.float32, device=device)
    y = torch.as_tensor(actions, dtype=torch.float32, device=device)
    policy.obs_norm.update(x)
    params = [p for n, p in policy.named_parameters() if n != "log_std"]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    losses = []
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen).to(device)
        total = 0.0
        for i in range(0, len(x), batch):
            idx = perm[i : i + batch]
            loss = torch.mean((policy(x[idx]) - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    return losses

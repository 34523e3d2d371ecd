"""Generalized advantage estimation with separate termination and timeout handling.

A termination (failure) ends the return: no bootstrap. A timeout ends the episode without failure: the
return is bootstrapped with the value of the true final observation (`timeout_values`). In both cases the
advantage chain is cut, because obs[t+1] already belongs to the next episode.
"""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminations: torch.Tensor,
    timeouts: torch.Tensor,
    timeout_values: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Returns (advantages [T, M], returns [T, M]) in reward units.

    rewards [T, M]; values [T+1, M] = V(obs[0..T]); terminations / timeouts [T, M] bool;
    timeout_values [T, M] = V(true final obs) where `timeouts` is set (ignored elsewhere).
    returns = advantages + values[:T] (the value targets).
    """
    steps = rewards.shape[0]
    done = (terminations | timeouts).to(rewards.dtype)
    # Value of the state that follows step t within the same episode (0 after a failure).
    next_values = torch.where(timeouts, timeout_values, values[1:])
    next_values = torch.where(terminations, torch.zeros_like(next_values), next_values)
    deltas = rewards + gamma * next_values - values[:-1]
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(steps - 1, -1, -1):
        running = deltas[t] + gamma * lam * (1.0 - done[t]) * running
        advantages[t] = running
    return advantages, advantages + values[:-1]

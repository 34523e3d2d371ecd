"""Fragments -> one flat training batch: current values, style rewards, combined rewards and GAE.

Values and style rewards are computed with the learner's *current* networks at batch time (the actor only
sends the task reward), so every sample in an update sees the same discriminator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from learner.amp import mixed_reward, style_reward
from learner.gae import compute_gae
from physhsi.config import Config
from physhsi.fragment import Fragment
from physhsi.models import Networks, gaussian_logp


@dataclass(frozen=True)
class Batch:
    """N = sum of T*M over the fragments, flattened in (fragment, t, m) order; float32 tensors.

    obs [N, Do], actions [N, A], behaviour_logp [N], advantages [N], returns [N] (reward units),
    amp_obs [N, Da], task_rewards [N], style_rewards [N], values [N] (reward units, before the update),
    old_logp [N] (log-prob of `actions` under the learner's pre-update policy and normalizer: the PPO
    ratio's denominator), is_weights [N] (min(is_clip, exp(is_logp - behaviour_logp)): truncated
    importance weights of the learner's pre-update policy against the actor's behaviour policy).
    """

    obs: torch.Tensor
    actions: torch.Tensor
    behaviour_logp: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    amp_obs: torch.Tensor
    task_rewards: torch.Tensor
    style_rewards: torch.Tensor
    values: torch.Tensor
    old_logp: torch.Tensor
    is_weights: torch.Tensor

    @property
    def size(self) -> int:
        """Returns N, the number of transitions."""
        return int(self.actions.shape[0])


def _tensor(x: object, device: torch.device, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.as_tensor(x, device=device).to(dtype)


def observations(fragments: Sequence[Fragment], device: torch.device) -> torch.Tensor:
    """Returns every policy observation the batch will evaluate, [sum (T+1)*M + K, Do] (for normalizers)."""
    rows = [_tensor(f.obs.reshape(-1, f.obs.shape[-1]), device) for f in fragments]
    rows += [_tensor(f.timeout_obs, device) for f in fragments if len(f.timeout_obs)]
    return torch.cat(rows)


def amp_observations(fragments: Sequence[Fragment], device: torch.device) -> torch.Tensor:
    """Returns the agent AMP observations of all fragments, [N, Da]."""
    return torch.cat([_tensor(f.amp_obs.reshape(-1, f.amp_obs.shape[-1]), device) for f in fragments])


def _logp(frag: Fragment, nets: Networks, device: torch.device) -> torch.Tensor:
    """Returns log pi(actions | obs) [T*M] of one fragment under `nets`' current policy (no grad)."""
    t, m = frag.steps, frag.num_envs
    mean = nets.policy(_tensor(frag.obs[:-1], device).reshape(t * m, -1))
    return gaussian_logp(_tensor(frag.actions, device).reshape(t * m, -1), mean, nets.policy.log_std)


@torch.no_grad()
def fragment_logp(fragments: Sequence[Fragment], nets: Networks, device: torch.device) -> torch.Tensor:
    """Returns log pi(actions | obs) [N] of all fragments (batch order) under `nets`' current policy."""
    return torch.cat([_logp(f, nets, device) for f in fragments])


@torch.no_grad()
def _fragment_targets(
    frag: Fragment, nets: Networks, cfg: Config, device: torch.device
) -> dict[str, torch.Tensor]:
    """Returns flat [T*M] advantages, returns, values, task and style rewards for one fragment."""
    t, m = frag.steps, frag.num_envs
    obs = _tensor(frag.obs, device)
    values = nets.value(obs.reshape((t + 1) * m, -1)).reshape(t + 1, m)
    timeouts = torch.as_tensor(frag.timeouts, device=device)
    terminations = torch.as_tensor(frag.terminations, device=device)
    timeout_values = torch.zeros((t, m), device=device)
    if len(frag.timeout_obs):
        # Boolean-mask assignment fills in row-major (t, m) order, the order of `timeout_obs`.
        timeout_values[timeouts] = nets.value(_tensor(frag.timeout_obs, device))
    old_logp = _logp(frag, nets, device)
    logits = nets.disc_logits(_tensor(frag.amp_obs, device).reshape(t * m, -1))
    style = style_reward(logits, cfg.amp.disc_reward_scale).reshape(t, m)
    task = _tensor(frag.task_rewards, device)
    rewards = mixed_reward(task, style, cfg.amp)
    adv, ret = compute_gae(
        rewards, values, terminations, timeouts, timeout_values, cfg.ppo.gamma, cfg.ppo.gae_lambda
    )
    return {
        "advantages": adv.reshape(-1),
        "returns": ret.reshape(-1),
        "values": values[:-1].reshape(-1),
        "task_rewards": task.reshape(-1),
        "style_rewards": style.reshape(-1),
        "old_logp": old_logp,
    }


def build_batch(
    fragments: Sequence[Fragment],
    nets: Networks,
    cfg: Config,
    device: torch.device,
    is_logp: torch.Tensor,
) -> Batch:
    """Returns the flat Batch of `fragments` with rewards and GAE from the current `nets` (no grad).

    `is_logp` [N] are the log-probs the importance weights compare with the actors' (`fragment_logp`
    under the policy as it was served, before this update changed the normalizer or std).
    """
    if not fragments:
        raise ValueError("build_batch needs at least one fragment")
    targets = [_fragment_targets(f, nets, cfg, device) for f in fragments]

    def cat(key: str) -> torch.Tensor:
        return torch.cat([tg[key] for tg in targets])

    behaviour = torch.cat([_tensor(f.logp.reshape(-1), device) for f in fragments])
    log_rho = torch.clamp(is_logp - behaviour, max=20.0)
    return Batch(
        obs=torch.cat([_tensor(f.obs[:-1].reshape(f.num_samples, -1), device) for f in fragments]),
        actions=torch.cat([_tensor(f.actions.reshape(f.num_samples, -1), device) for f in fragments]),
        behaviour_logp=behaviour,
        advantages=cat("advantages"),
        returns=cat("returns"),
        amp_obs=amp_observations(fragments, device),
        task_rewards=cat("task_rewards"),
        style_rewards=cat("style_rewards"),
        values=cat("values"),
        old_logp=cat("old_logp"),
        is_weights=torch.clamp(torch.exp(log_rho), max=cfg.ppo.is_clip),
    )

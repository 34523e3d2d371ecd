"""The Learner: ingests fragments, trains PPO + the scene-conditioned AMP discriminator, versions weights.

One Adam optimizer over policy, value and discriminator with the combined loss
`policy + critic_coef * value + bounds_coef * bounds + disc_coef * disc` (as the public AMP code). Gradient
norms are clipped per network so a large discriminator gradient cannot shrink the policy step.
All randomness of an update (minibatch order, demo/replay draws, replay subsampling) comes from one numpy
Generator that is part of the state, so a resumed learner continues bit-for-bit.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from learner.amp import mixed_reward
from learner.amp import style_reward as amp_style_reward
from learner.batch import Batch, amp_observations, build_batch, fragment_logp, observations
from learner.fused import disc_loss, policy_value
from learner.ppo import bounds_loss, normalize_advantages, ppo_clip_loss, value_loss
from learner.replay import SampleBuffer
from physhsi import metric_keys
from physhsi.config import Config
from physhsi.errors import DataError
from physhsi.fragment import Fragment, ValueBounds
from physhsi.humanoid.constants import NUM_DOFS
from physhsi.models import Networks, PolicyState, gaussian_logp
from physhsi.seeding import derive_seed

DemoSampler = Callable[[int, np.random.Generator], np.ndarray]
KL_LR_FACTOR = 1.5  # rl_games' adaptive schedule step
COUNTERS = metric_keys.COUNTERS
# The core asserts shapes and finiteness only; how large a value may be is the service's admission rule.
_UNBOUNDED = ValueBounds(
    obs=math.inf, amp_obs=math.inf, action=math.inf, logp=math.inf, reward=math.inf, episode_return=math.inf
)


def _initial_action(cfg: Config, action_dim: int) -> np.ndarray | None:
    """Returns the humanoid's standing action [28] as the initial policy mean, or None (other problems)."""
    from physhsi.humanoid.constants import standing_action

    return standing_action() if cfg.ppo.standing_init and action_dim == NUM_DOFS else None


def scheduled_log_std(cfg: Config, samples_trained: int) -> float:
    """Returns the exploration log-std after `samples_trained` samples: linear from action_log_std to
    action_log_std_final over ppo.action_std_warmup_samples (normalized action units)."""
    ppo = cfg.ppo
    frac = min(1.0, samples_trained / ppo.action_std_warmup_samples) if ppo.action_std_warmup_samples else 1.0
    return ppo.action_log_std + frac * (ppo.action_log_std_final - ppo.action_log_std)


def adapt_learning_rate(cfg: Config, lr: float, approx_kl: float) -> float:
    """Returns the next learning rate for an epoch whose mean approx KL was `approx_kl` (see kl_target)."""
    ppo = cfg.ppo
    if ppo.kl_target <= 0 or not np.isfinite(approx_kl):
        return lr
    if approx_kl > 2.0 * ppo.kl_target:
        lr /= KL_LR_FACTOR
    elif approx_kl < 0.5 * ppo.kl_target:
        lr *= KL_LR_FACTOR
    return float(np.clip(lr, ppo.min_learning_rate, ppo.max_learning_rate))


class Learner:
    """PPO + AMP learner over `Fragment`s; see docs/architecture.md for the interface contract."""

    def __init__(
        self,
        cfg: Config,
        obs_dim: int,
        amp_dim: int,
        demo_sampler: DemoSampler,
        device: str = "cpu",
        *,
        action_dim: int = NUM_DOFS,
    ) -> None:
        self.cfg = cfg
        self.obs_dim, self.amp_dim, self.action_dim = obs_dim, amp_dim, action_dim
        self.device = torch.device(device)
        self._demo_sampler = demo_sampler
        with torch.random.fork_rng(devices=[]):  # init from the config seed without touching global RNG
            torch.manual_seed(derive_seed(cfg.learner.seed, "networks"))
            self.nets = Networks(
                obs_dim,
                amp_dim,
                action_dim,
                policy_hidden=cfg.ppo.policy_hidden,
                value_hidden=cfg.ppo.value_hidden,
                disc_hidden=cfg.amp.disc_hidden,
                action_log_std=cfg.ppo.action_log_std,
                learn_std=cfg.ppo.learn_action_std,
                init_action=_initial_action(cfg, action_dim),
            ).to(self.device)
        # The fused Adam kernel: one pass over all 2M parameters instead of ~10 tensor ops per parameter
        # (12 -> 2 ms per step on the 2-core VM, about 8 % of a --quick update; same math to float rounding).
        self._fused_adam = self.device.type in ("cpu", "cuda")
        self.optimizer = torch.optim.Adam(
            self.nets.parameters(), lr=cfg.ppo.learning_rate, eps=1e-8, fused=self._fused_adam
        )
        self.rng = np.random.default_rng(derive_seed(cfg.learner.seed, "learner"))
        self.replay = SampleBuffer(cfg.amp.replay_size, amp_dim, cfg.amp.replay_keep_prob, self.device)
        self.demos = SampleBuffer(cfg.amp.demo_buffer_size, amp_dim, 1.0, self.device)
        self.version = 0
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self._pending: list[Fragment] = []
        self._pending_samples = 0

    # ------------------------------------------------------------------ data in
    def ingest(self, fragment: Fragment) -> bool:
        """Queues `fragment` for the next update and counts it; returns True.

        Admission (value bounds, dedupe, staleness) is the service's (`learner.service.ingest`); the core
        trains what it is given. It asserts what training needs: shapes matching its dims, finite values
        (DataError otherwise) and a policy version it has had (not ahead of `version`).
        """
        fragment.validate(self.obs_dim, self.amp_dim, self.action_dim, _UNBOUNDED)
        if fragment.policy_version > self.version:
            raise DataError(
                f"fragment field 'policy_version': {fragment.policy_version} is ahead of the learner's "
                f"version {self.version}"
            )
        self.counters[metric_keys.FRAGMENTS_RECEIVED] += 1
        self.counters[metric_keys.SAMPLES_RECEIVED] += fragment.num_samples
        self._pending.append(fragment)
        self._pending_samples += fragment.num_samples
        return True

    def ready(self) -> bool:
        """Returns True when the queued fragments hold at least `cfg.ppo.batch_samples` transitions."""
        return self._pending_samples >= self.cfg.ppo.batch_samples

    @property
    def pending_samples(self) -> int:
        """Returns the number of queued, not yet trained transitions."""
        return self._pending_samples

    def policy_state(self) -> PolicyState:
        """Returns the current policy weights + obs normalizer as a PolicyState tagged with `version`."""
        return PolicyState.from_module(self.nets.policy, self.version)

    @torch.no_grad()
    def style_reward(self, amp_obs: np.ndarray) -> np.ndarray:
        """Returns the style reward r_S [N] (before w_S) of raw AMP observations [N, Da] (float32)."""
        logits = self.nets.disc_logits(torch.as_tensor(amp_obs, dtype=torch.float32, device=self.device))
        return amp_style_reward(logits, self.cfg.amp.disc_reward_scale).cpu().numpy()

    # ------------------------------------------------------------------ update
    def _fetch_demos(self, n: int, rng: np.random.Generator | None = None) -> torch.Tensor:
        """Returns n demo rows [n, Da] from the injected sampler (drawing from `rng`, default the learner's);
        raises DataError on a bad shape/value."""
        rows = np.asarray(self._demo_sampler(n, self.rng if rng is None else rng), dtype=np.float32)
        if rows.shape != (n, self.amp_dim):
            raise DataError(f"demo sampler: expected shape [{n}, {self.amp_dim}], got {list(rows.shape)}")
        if not np.all(np.isfinite(rows)):
            raise DataError("demo sampler: returned NaN or Inf")
        return torch.from_numpy(rows).to(self.device)

    def update(self) -> dict[str, float]:
        """Trains on all queued fragments (PPO epochs + discriminator) and returns metrics.

        Metrics: losses, mean task/style/combined reward, disc accuracy and mean logits on demo and agent
        samples, clip fraction, approx KL, samples trained, the new `version`, and the counters.
        """
        if not self._pending:
            raise RuntimeError("Learner.update() called with no queued fragments")
        frags, self._pending, self._pending_samples = self._pending, [], 0
        if len(self.demos) == 0:
            self.demos.store(self._fetch_demos(self.cfg.amp.demo_buffer_size), self.rng)
        # Importance weights compare the learner's policy as it was when these fragments' versions were
        # served (weights, normalizer and std before this update's changes) with the actor's: exactly 1
        # for current-version fragments, < 1 where an older version chose differently.
        is_logp = fragment_logp(frags, self.nets, self.device)
        self._schedule_std()
        self.nets.policy.obs_norm.update(observations(frags, self.device))
        agent_amp = amp_observations(frags, self.device)
        self.nets.amp_norm.update(torch.cat([agent_amp, self.demos.sample(len(agent_amp), self.rng)]))
        batch = build_batch(frags, self.nets, self.cfg, self.device, is_logp)
        self.nets.value_norm.update(batch.returns)
        stats = self._train_epochs(batch)
        self.replay.store(agent_amp, self.rng)
        self.version += 1
        self.counters[metric_keys.UPDATES] += 1
        self.counters[metric_keys.SAMPLES_TRAINED] += batch.size
        return self._metrics(batch, frags, stats)

    @property
    def learning_rate(self) -> float:
        """Returns the optimizer's current learning rate."""
        return float(self.optimizer.param_groups[0]["lr"])

    def _schedule_std(self) -> None:
        """Sets the policy's log-std buffer from the schedule (no-op when the std is learned)."""
        if self.cfg.ppo.learn_action_std:
            return
        value = scheduled_log_std(self.cfg, self.counters[metric_keys.SAMPLES_TRAINED])
        self.nets.policy.log_std.fill_(value)

    def _train_epochs(self, batch: Batch) -> dict[str, list[float]]:
        """Runs cfg.ppo.epochs passes of shuffled minibatches; returns per-minibatch diagnostics.

        Advantages are normalized, then weighted by the truncated importance ratio between the learner's
        pre-update policy and the actor's behaviour policy (1 for on-policy fragments). The learning rate
        adapts to the KL of each epoch.
        """
        ppo = self.cfg.ppo
        adv = normalize_advantages(batch.advantages) if ppo.normalize_advantage else batch.advantages
        adv = adv * batch.is_weights
        target_v = self.nets.value_norm.normalize(batch.returns, clip=False)
        # Every per-sample input of a PPO step in one [N, Do + A + 3] tensor: one gather per epoch, and each
        # minibatch is a contiguous slice of it (not five small gathers per step).
        packed = torch.cat([batch.obs, batch.actions, torch.stack([batch.old_logp, adv, target_v], 1)], 1)
        stats: dict[str, list[float]] = defaultdict(list)
        mb = min(ppo.minibatch_size, batch.size)
        for _ in range(ppo.epochs):
            self.demos.store(self._fetch_demos(self.cfg.amp.demo_batch_size), self.rng)
            perm = torch.from_numpy(self.rng.permutation(batch.size)).to(self.device)
            shuffled = packed[perm]
            first = len(stats[metric_keys.APPROX_KL])
            for start in range(0, batch.size - mb + 1, mb):  # drop a ragged tail: equal-size steps
                amp_rows = batch.amp_obs[perm[start : start + min(mb, self.cfg.amp.disc_minibatch_size)]]
                self._train_minibatch(shuffled[start : start + mb], amp_rows, stats)
            lr = adapt_learning_rate(
                self.cfg, self.learning_rate, float(np.mean(stats[metric_keys.APPROX_KL][first:]))
            )
            for group in self.optimizer.param_groups:
                group["lr"] = lr
        return stats

    def _train_minibatch(
        self, rows: torch.Tensor, amp_rows: torch.Tensor, stats: dict[str, list[float]]
    ) -> None:
        """One optimizer step; appends diagnostics to `stats`.

        rows [B, Do + A + 3]: obs, actions, old log-prob, weighted advantage, normalized value target;
        amp_rows [b, Da]: the agent AMP observations of the first b <= B of those samples.
        """
        cfg = self.cfg
        obs, actions, scalars = rows.split([self.obs_dim, self.action_dim, 3], 1)
        old_logp, adv, target_v = scalars.unbind(1)
        mean, pred_v = policy_value(self.nets, obs)
        logp = gaussian_logp(actions, mean, self.nets.policy.log_std)
        pl = ppo_clip_loss(logp, old_logp, adv, cfg.ppo.clip_ratio)
        vl = value_loss(pred_v, target_v)
        bl = bounds_loss(mean)
        disc_total, disc_stats = self._disc_loss(amp_rows)
        loss = (
            pl.loss
            + cfg.ppo.critic_coef * vl
            + cfg.ppo.bounds_loss_coef * bl
            + cfg.amp.disc_coef * disc_total
        )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nets: dict[str, nn.Module] = {"policy": self.nets.policy, "value": self.nets.value_net}
        nets["disc"] = self.nets.disc
        for name, module in nets.items():
            norm = nn.utils.clip_grad_norm_(module.parameters(), cfg.ppo.grad_norm)
            stats[metric_keys.GRAD_NORMS[name]].append(float(norm))
        self.optimizer.step()
        stats[metric_keys.POLICY_LOSS].append(float(pl.loss.detach()))
        stats[metric_keys.VALUE_LOSS].append(float(vl.detach()))
        stats[metric_keys.BOUNDS_LOSS].append(float(bl.detach()))
        stats[metric_keys.CLIP_FRACTION].append(float(pl.clip_fraction))
        stats[metric_keys.APPROX_KL].append(float(pl.approx_kl))
        for key, value in disc_stats.items():
            stats[key].append(value)

    def _disc_loss(self, agent_rows: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """Returns the discriminator loss (scalar) for agent rows [B, Da] + replay vs demo, and stats."""
        replay = self.replay.sample(len(agent_rows), self.rng)  # before the demos: the RNG's draw order
        demo = self.demos.sample(len(agent_rows), self.rng)
        return disc_loss(self.nets, self.cfg.amp, demo, torch.cat([agent_rows, replay]))

    def _metrics(
        self, batch: Batch, frags: list[Fragment], stats: dict[str, list[float]]
    ) -> dict[str, float]:
        """Returns the flat metrics dict of one update (keys: `physhsi.metric_keys.UPDATE_KEYS`).

        Means over minibatches of the step diagnostics, batch reward stats, the finished episodes' means
        and the counters.
        """
        out = {key: float(np.mean(values)) for key, values in stats.items()}
        reward = mixed_reward(batch.task_rewards, batch.style_rewards, self.cfg.amp)
        clip = stats[metric_keys.CLIP_FRACTION]
        out.update(
            {
                metric_keys.LEARNING_RATE: self.learning_rate,
                metric_keys.ACTION_STD: float(torch.exp(self.nets.policy.log_std.detach()).mean()),
                metric_keys.CLIP_FRACTION_FIRST: clip[0] if clip else 0.0,
                metric_keys.IS_WEIGHT_MEAN: float(batch.is_weights.mean()),
                # vs the updated version
                metric_keys.POLICY_LAG: float(np.mean([self.version - 1 - f.policy_version for f in frags])),
                metric_keys.TASK_REWARD: float(batch.task_rewards.mean()),
                metric_keys.STYLE_REWARD: float(batch.style_rewards.mean()),
                metric_keys.REWARD: float(reward.mean()),
                metric_keys.VALUE_MEAN: float(batch.values.mean()),
                metric_keys.RETURN_MEAN: float(batch.returns.mean()),
                metric_keys.ADVANTAGE_STD: float(batch.advantages.std()) if batch.size > 1 else 0.0,
                metric_keys.BATCH_SAMPLES: float(batch.size),
                metric_keys.VERSION: float(self.version),
            }
        )
        out.update(self._episode_metrics(frags))
        var_returns = float(batch.returns.var()) if batch.size > 1 else 0.0
        if var_returns > 0.0:  # 1 - Var(returns - values) / Var(returns); undefined for constant returns
            out[metric_keys.EXPLAINED_VARIANCE] = (
                1.0 - float((batch.returns - batch.values).var()) / var_returns
            )
        out.update({key: float(value) for key, value in self.counters.items()})
        return out

    def _episode_metrics(self, frags: list[Fragment]) -> dict[str, float]:
        """Returns the means over the episodes `frags` finished (no key where they finished none)."""
        out: dict[str, float] = {}
        returns = np.concatenate([f.episode_returns for f in frags])
        if len(returns):
            out[metric_keys.EPISODE_RETURN] = float(returns.mean())
            out[metric_keys.EPISODES] = float(len(returns))
        successes = np.concatenate([f.episode_successes for f in frags])
        if len(successes):
            out[metric_keys.SUCCESS_RATE] = float(successes.mean())
        lengths = np.concatenate([f.episode_lengths for f in frags])  # [E] control steps
        if len(lengths):
            out[metric_keys.EPISODE_LENGTH] = float(lengths.mean())
            out[metric_keys.EPISODE_LENGTH_S] = out[metric_keys.EPISODE_LENGTH] / self.cfg.env.control_hz
        falls = np.concatenate([f.episode_falls for f in frags])  # [E] 1 = ended by termination
        if len(falls):
            out[metric_keys.FALL_RATE] = float(falls.mean())
        return out

    # ------------------------------------------------------------------ state
    def _rebuild_demos(self, version: int) -> None:
        """Refills the demo pool with fresh sampler rows, drawn from an RNG of its own.

        The learner RNG is untouched, so every later draw (minibatches, replay, demo top-ups) is the same
        as in the run that wrote the checkpoint; only the pool's rows are new draws from the same motions.
        """
        rng = np.random.default_rng(derive_seed(self.cfg.learner.seed, "demo-rebuild", version))
        self.demos = SampleBuffer(self.cfg.amp.demo_buffer_size, self.amp_dim, 1.0, self.device)
        self.demos.store(self._fetch_demos(self.cfg.amp.demo_buffer_size, rng), rng)

    def state_dict(self) -> dict[str, Any]:
        """Returns everything needed to resume exactly, as tensors and plain Python types only.

        Not included: queued fragments (a resumed learner starts with an empty queue) and the demo pool
        (180 MB at the default size), which `load_state_dict` redraws from the demo sampler."""
        return {
            "dims": {"obs": self.obs_dim, "amp": self.amp_dim, "action": self.action_dim},
            "nets": self.nets.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.replay.state_dict(),
            "demo_rows": len(self.demos),  # 0 = the pool was never filled (no update yet)
            "numpy_rng": json.dumps(self.rng.bit_generator.state),
            "torch_rng": torch.get_rng_state(),
            "version": self.version,
            "counters": dict(self.counters),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores `state_dict()` output; raises DataError when it belongs to different dimensions."""
        dims = {"obs": self.obs_dim, "amp": self.amp_dim, "action": self.action_dim}
        if state.get("dims") != dims:
            raise DataError(f"learner state: dims {state.get('dims')} do not match this learner's {dims}")
        try:
            self.nets.load_state_dict(state["nets"])
            # Saved groups carry their own `fused` flag (None before the fused kernel was used), and the
            # loaded groups keep it: set it to this learner's first, which also puts `step` where it goes.
            groups = [{**group, "fused": self._fused_adam} for group in state["optimizer"]["param_groups"]]
            self.optimizer.load_state_dict({**state["optimizer"], "param_groups": groups})
        except (RuntimeError, ValueError, KeyError) as exc:
            raise DataError(f"learner state: network/optimizer tensors do not fit: {exc}") from None
        self.replay.load_state_dict(state["replay"])
        if "demos" in state:  # written before the demo pool was left out of checkpoints
            self.demos.load_state_dict(state["demos"])
        elif int(state.get("demo_rows", 0)) > 0:  # an unfilled pool fills on the next update instead
            self._rebuild_demos(int(state["version"]))
        self.rng.bit_generator.state = json.loads(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        self.version = int(state["version"])
        self.counters = {key: int(state["counters"].get(key, 0)) for key in COUNTERS}
        self._pending, self._pending_samples = [], 0

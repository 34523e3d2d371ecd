"""Hopper-v5 rollouts for `bench/ppo_vs_sb3.py`: our learner's fragment collector, the shared episode log
and the deterministic evaluation both sides are scored with. A module, not a script (`make bench` runs only
the bench files with a `__main__`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy

ENV_ID = "Hopper-v5"
EVAL_SEED_OFFSET = 1_000_000  # evaluation episodes use reset seeds disjoint from training


class EpisodeLog:
    """Finished training episodes as (global end step, return, length), shared by both sides."""

    def __init__(self) -> None:
        self.ends: list[int] = []
        self.returns: list[float] = []
        self.lengths: list[int] = []

    def add(self, end_step: int, ret: float, length: int) -> None:
        """Records one finished episode."""
        self.ends.append(end_step)
        self.returns.append(ret)
        self.lengths.append(length)

    def recent_mean(self, k: int = 10) -> float:
        """Returns the mean return of the last k episodes (NaN when none finished)."""
        return float(np.mean(self.returns[-k:])) if self.returns else float("nan")

    def tail_mean(self, total_steps: int, frac: float = 0.1) -> tuple[float, int]:
        """Returns (mean return, count) of episodes that ended in the last `frac` of `total_steps`."""
        start = total_steps * (1.0 - frac)
        tail = [r for e, r in zip(self.ends, self.returns, strict=True) if e > start]
        return (float(np.mean(tail)) if tail else float("nan")), len(tail)


class HopperCollector:
    """M Hopper-v5 envs stepped in a plain loop; `collect` returns one Fragment of T steps."""

    def __init__(self, num_envs: int, seed: int, log: EpisodeLog) -> None:
        self.envs = [gym.make(ENV_ID) for _ in range(num_envs)]
        space = self.envs[0].action_space
        assert isinstance(space, gym.spaces.Box)
        self.low, self.high = space.low, space.high
        self.obs = np.stack([env.reset(seed=seed * 1000 + i)[0] for i, env in enumerate(self.envs)])
        self.ep_ret = np.zeros(num_envs)
        self.ep_len = np.zeros(num_envs, np.int64)
        self.rng = np.random.default_rng(seed)
        self.log, self.steps, self.seq = log, 0, 0
        self.has_ep_fields = {f.name for f in dataclasses.fields(Fragment)} >= {"episode_lengths"}

    def _step_env(self, i: int, action: np.ndarray, out: dict[str, Any]) -> np.ndarray:
        """Steps env i (action clipped to the box); records reward/done flags; returns the next obs."""
        obs, reward, terminated, truncated, _ = self.envs[i].step(np.clip(action, self.low, self.high))
        self.ep_ret[i] += float(reward)
        self.ep_len[i] += 1
        out["rew"].append(float(reward))
        out["term"].append(bool(terminated))
        out["tout"].append(bool(truncated and not terminated))
        if not (terminated or truncated):
            return np.asarray(obs)
        if not terminated:
            out["timeout_obs"].append(np.asarray(obs, np.float32))
        out["episodes"].append((float(self.ep_ret[i]), int(self.ep_len[i]), float(terminated)))
        self.log.add(self.steps + i + 1, float(self.ep_ret[i]), int(self.ep_len[i]))
        self.ep_ret[i], self.ep_len[i] = 0.0, 0
        return np.asarray(self.envs[i].reset()[0])

    def collect(self, policy: InferencePolicy, horizon: int) -> Fragment:
        """Runs `horizon` steps of every env with stochastic `policy`; returns the Fragment."""
        m = len(self.envs)
        obs, acts, logps = [self.obs.astype(np.float32)], [], []
        out: dict[str, list[Any]] = {k: [] for k in ("rew", "term", "tout", "timeout_obs", "episodes")}
        for _ in range(horizon):
            action, logp = policy.act(obs[-1], rng=self.rng)
            self.obs = np.stack([self._step_env(i, action[i], out) for i in range(m)])
            self.steps += m  # env steps, as SB3 counts them
            obs.append(self.obs.astype(np.float32))
            acts.append(action)  # the unclipped sample: its logp is what the learner corrects for
            logps.append(logp)
        return self._fragment(policy.version, obs, acts, logps, out)

    def _fragment(
        self,
        version: int,
        obs: list[np.ndarray],
        acts: list[np.ndarray],
        logps: list[np.ndarray],
        out: dict[str, list[Any]],
    ) -> Fragment:
        """Packs one rollout into a Fragment (shapes as documented in physhsi.fragment)."""
        t, m = len(acts), len(self.envs)
        eps = np.asarray(out["episodes"], np.float64).reshape(-1, 3)
        extra: dict[str, np.ndarray] = {}
        if self.has_ep_fields:
            extra = {
                "episode_lengths": eps[:, 1].astype(np.int32),
                "episode_falls": eps[:, 2].astype(np.float32),
            }
        self.seq += 1
        return Fragment(
            actor_id="bench-hopper",
            incarnation="0",
            seq=self.seq,
            policy_version=version,
            task="hopper",
            obs=np.stack(obs),
            amp_obs=np.zeros((t, m, 1), np.float32),
            actions=np.stack(acts).astype(np.float32),
            logp=np.stack(logps).astype(np.float32),
            task_rewards=np.asarray(out["rew"], np.float32).reshape(t, m),
            terminations=np.asarray(out["term"], bool).reshape(t, m),
            timeouts=np.asarray(out["tout"], bool).reshape(t, m),
            timeout_obs=np.asarray(out["timeout_obs"], np.float32).reshape(-1, self.obs.shape[1]),
            episode_returns=eps[:, 0].astype(np.float32),
            episode_successes=np.zeros(len(eps), np.float32),
            **extra,
        )


# ------------------------------------------------------------------ evaluation
def evaluate(act: Callable[[np.ndarray], np.ndarray], episodes: int, seed: int) -> list[float]:
    """Returns the returns of `episodes` deterministic Hopper-v5 episodes of `act` (obs [Do] -> action)."""
    env = gym.make(ENV_ID)
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED_OFFSET + 100 * seed + ep)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(np.clip(act(obs), space.low, space.high))
            total += float(reward)
            done = bool(terminated or truncated)
        returns.append(total)
    env.close()
    return returns

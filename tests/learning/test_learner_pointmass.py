"""PPO (through ingest/update, the service's path) learns a 2-D point mass reaching a random goal."""

from __future__ import annotations

import numpy as np
import pytest

from learner.learner import Learner
from physhsi.config import Config
from physhsi.config.loader import build
from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy

M, T, EPISODE, STEP = 32, 16, 25, 0.1


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class PointMass:
    """M point masses in [-1, 1]^2; action = velocity command (clipped to [-1, 1]) * STEP per step."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.pos = np.zeros((M, 2))
        self.goal = np.zeros((M, 2))
        self.t = np.zeros(M, dtype=int)
        self.ret = np.zeros(M)
        self.reset(np.ones(M, dtype=bool))

    def reset(self, mask: np.ndarray) -> None:
        n = int(mask.sum())
        self.pos[mask] = self.rng.uniform(-1, 1, (n, 2))
        self.goal[mask] = self.rng.uniform(-1, 1, (n, 2))
        self.t[mask] = 0
        self.ret[mask] = 0.0

    def obs(self) -> np.ndarray:
        return np.concatenate([self.pos, self.goal, self.goal - self.pos], 1).astype(np.float32)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns (reward [M], amp_obs [M, 4], timeouts [M], finished returns)."""
        before = self.pos.copy()
        self.pos = np.clip(self.pos + STEP * np.clip(action[:, :2], -1, 1), -1.5, 1.5)
        reward = -np.linalg.norm(self.goal - self.pos, axis=1)
        self.ret += reward
        self.t += 1
        timeouts = self.t >= EPISODE
        return reward, np.concatenate([before, self.pos], 1), timeouts, self.ret[timeouts].copy()


def rollout(env: PointMass, policy: InferencePolicy, rng: np.random.Generator, seq: int) -> Fragment:
    obs, amp, acts, logps, rews, touts, tobs, finished = [env.obs()], [], [], [], [], [], [], []
    for _ in range(T):
        a, lp = policy.act(obs[-1], rng=rng)
        r, amp_t, timeout, rets = env.step(a)
        if timeout.any():
            tobs.append(env.obs()[timeout])
            env.reset(timeout)
        finished.append(rets)
        obs.append(env.obs())
        amp.append(amp_t)
        acts.append(a)
        logps.append(lp)
        rews.append(r)
        touts.append(timeout)
    f32 = np.float32
    return Fragment(
        actor_id="pm",
        incarnation="0",
        seq=seq,
        policy_version=policy.version,
        task="reach",
        obs=np.stack(obs),
        amp_obs=np.stack(amp).astype(f32),
        actions=np.stack(acts),
        logp=np.stack(logps),
        task_rewards=np.stack(rews).astype(f32),
        terminations=np.zeros((T, M), bool),
        timeouts=np.stack(touts),
        timeout_obs=np.concatenate(tobs) if tobs else np.zeros((0, 6), f32),
        episode_returns=np.concatenate(finished).astype(f32),
    )


def evaluate(policy: InferencePolicy, seed: int) -> float:
    env = PointMass(np.random.default_rng(seed))
    total = np.zeros(M)
    for _ in range(EPISODE):
        a, _ = policy.act(env.obs(), deterministic=True)
        r, *_ = env.step(a)
        total += r
    return float(total.mean())


def config() -> Config:
    return build(
        Config,
        {
            "ppo": {
                "policy_hidden": [64, 64],
                "value_hidden": [64, 64],
                "action_log_std": -1.0,
                "learning_rate": 1e-3,
                "gamma": 0.95,
                "batch_samples": 2 * M * T,
                "minibatch_size": 256,
                "epochs": 5,
            },
            "amp": {
                "task_reward_weight": 1.0,
                "style_reward_weight": 0.0,
                "disc_hidden": [16],
                "disc_minibatch_size": 64,
                "demo_batch_size": 16,
                "demo_buffer_size": 256,
                "replay_size": 512,
            },
            "learner": {"seed": 3},
        },
    )


@pytest.mark.slow
def test_ppo_learns_point_mass_reaching() -> None:
    learner = Learner(config(), 6, 4, lambda n, rng: rng.normal(size=(n, 4)), action_dim=2)
    rng = np.random.default_rng(0)
    env = PointMass(rng)
    before = evaluate(InferencePolicy.from_state(learner.policy_state()), seed=99)
    seq = 0
    for _ in range(40):
        policy = InferencePolicy.from_state(learner.policy_state())
        while not learner.ready():
            assert learner.ingest(rollout(env, policy, rng, seq))
            seq += 1
        metrics = learner.update()
    after = evaluate(InferencePolicy.from_state(learner.policy_state()), seed=99)
    # Heading to the goal at unit speed scores about -5 here, standing still about -22 (seed 99).
    assert after > -9.0, (before, after, metrics)
    assert after > before + 10.0
    assert metrics["version"] == 40.0 and metrics["updates"] == 40.0

"""The discriminator separates two known distributions, and its style reward alone drives a policy
toward the demo distribution (style-only AMP on a one-step toy)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from learner.learner import Learner
from physhsi.config import Config
from physhsi.config.loader import build
from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy

M, T, AMP = 32, 8, 2


pytestmark = pytest.mark.usefixtures("one_torch_thread")


DEMO_MEAN = np.array([0.5, -0.5])
AGENT_MEAN = -DEMO_MEAN


def demo_sampler(n: int, rng: np.random.Generator) -> np.ndarray:
    return (DEMO_MEAN + 0.05 * rng.standard_normal((n, AMP))).astype(np.float32)


def config(task_w: float, style_w: float) -> Config:
    return build(
        Config,
        {
            "ppo": {
                "policy_hidden": [32],
                "value_hidden": [32],
                "action_log_std": -1.5,
                "learning_rate": 1e-3,
                "gamma": 0.5,
                "batch_samples": 2 * M * T,
                "minibatch_size": 128,
                "epochs": 4,
            },
            "amp": {
                "task_reward_weight": task_w,
                "style_reward_weight": style_w,
                "disc_hidden": [32, 32],
                "disc_minibatch_size": 128,
                "demo_batch_size": 64,
                "demo_buffer_size": 2048,
                "replay_size": 2048,
            },
            "learner": {"seed": 5},
        },
    )


def fragment(
    seq: int, version: int, amp_obs: np.ndarray, actions: np.ndarray, logp: np.ndarray, obs: np.ndarray
) -> Fragment:
    return Fragment(
        actor_id="toy",
        incarnation="0",
        seq=seq,
        policy_version=version,
        task="toy",
        obs=obs,
        amp_obs=amp_obs.astype(np.float32),
        actions=actions,
        logp=logp,
        task_rewards=np.zeros((T, M), np.float32),
        terminations=np.zeros((T, M), bool),
        timeouts=np.zeros((T, M), bool),
        timeout_obs=np.zeros((0, obs.shape[-1]), np.float32),
    )


@pytest.mark.slow
def test_discriminator_separates_and_style_reward_orders_by_distance() -> None:
    learner = Learner(config(1.0, 0.0), 2, AMP, demo_sampler, action_dim=2)
    rng = np.random.default_rng(0)
    for seq in range(60):
        amp = AGENT_MEAN + 0.05 * rng.standard_normal((T, M, AMP))
        obs = rng.standard_normal((T + 1, M, 2)).astype(np.float32)
        acts = rng.standard_normal((T, M, 2)).astype(np.float32)
        learner.ingest(fragment(seq, learner.version, amp, acts, np.zeros((T, M), np.float32), obs))
        if learner.ready():
            metrics = learner.update()
    assert metrics["disc_demo_acc"] > 0.95 and metrics["disc_agent_acc"] > 0.95, metrics
    assert metrics["disc_demo_logit"] > 0.0 > metrics["disc_agent_logit"]
    # A "policy" whose samples move from the agent distribution toward the demo one earns more reward.
    rewards = []
    for alpha in np.linspace(0.0, 1.0, 5):
        centre = (1 - alpha) * AGENT_MEAN + alpha * DEMO_MEAN
        rewards.append(learner.style_reward(centre + 0.05 * rng.standard_normal((512, AMP))).mean())
    assert all(b > a for a, b in itertools.pairwise(rewards)), rewards
    assert rewards[-1] > 1.0 > rewards[0]


@pytest.mark.slow
def test_style_reward_alone_pulls_the_policy_to_the_demo_distribution() -> None:
    learner = Learner(config(0.0, 1.0), 2, AMP, demo_sampler, action_dim=2)
    rng = np.random.default_rng(1)
    initial = InferencePolicy.from_state(learner.policy_state())
    seq = 0
    for _ in range(40):
        policy = InferencePolicy.from_state(learner.policy_state())
        while not learner.ready():
            obs = rng.standard_normal((T + 1, M, 2)).astype(np.float32)
            acts, logp = zip(*(policy.act(obs[t], rng=rng) for t in range(T)), strict=True)
            acts_a = np.stack(acts)
            # The discriminator sees the motion itself: here the action is the transition.
            learner.ingest(fragment(seq, policy.version, np.clip(acts_a, -1, 1), acts_a, np.stack(logp), obs))
            seq += 1
        learner.update()
    final = InferencePolicy.from_state(learner.policy_state())
    probe = rng.standard_normal((512, 2)).astype(np.float32)
    mean, _ = final.act(probe, deterministic=True)
    start_dist = float(np.linalg.norm(DEMO_MEAN))  # the policy mean starts near 0
    assert np.linalg.norm(mean.mean(0) - DEMO_MEAN) < 0.4 * start_dist, mean.mean(0)
    # Judged by the same (final) discriminator, the trained policy's motion earns more style reward
    # than the initial policy's. (Per-update rewards are not monotone: the discriminator keeps adapting.)
    before = learner.style_reward(np.clip(initial.act(probe, rng=rng)[0], -1, 1)).mean()
    after = learner.style_reward(np.clip(final.act(probe, rng=rng)[0], -1, 1)).mean()
    assert after > before + 0.1, (before, after)

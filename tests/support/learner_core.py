"""A tiny learner core and its data for the learner unit tests: toy sizes, random-walk fragments."""

from __future__ import annotations

import numpy as np

from learner.learner import Learner
from physhsi.config import Config
from physhsi.config.loader import build
from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy

OBS, AMP, ACT = 6, 4, 3


def tiny_config(**ppo: object) -> Config:
    """Returns a Config with 16-unit networks and small batches (`ppo` overrides ppo fields)."""
    return build(
        Config,
        {
            "ppo": {
                "policy_hidden": [16],
                "value_hidden": [16],
                "batch_samples": 64,
                "minibatch_size": 32,
                "epochs": 2,
                "max_policy_lag": 2,
                **ppo,
            },
            "amp": {
                "disc_hidden": [16],
                "disc_minibatch_size": 16,
                "demo_batch_size": 8,
                "demo_buffer_size": 64,
                "replay_size": 100,
            },
        },
    )


def demo_sampler(n: int, rng: np.random.Generator) -> np.ndarray:
    """Returns n toy discriminator demos float32 [n, AMP]."""
    return rng.normal(1.0, 0.3, size=(n, AMP)).astype(np.float32)


def make_fragment(
    learner: Learner,
    seq: int,
    seed: int,
    version: int | None = None,
    t: int = 8,
    m: int = 4,
    actor: str = "a0",
) -> Fragment:
    """Random-walk data acted by the learner's own current policy (the actor path)."""
    rng = np.random.default_rng(seed)
    policy = InferencePolicy.from_state(learner.policy_state())
    obs = rng.normal(size=(t + 1, m, OBS)).astype(np.float32)
    actions, logp = zip(*(policy.act(obs[i], rng=rng) for i in range(t)), strict=True)
    u = rng.random((t, m))
    timeouts = u < 0.1
    return Fragment(
        actor_id=actor,
        incarnation="i0",
        seq=seq,
        policy_version=learner.version if version is None else version,
        task="toy",
        obs=obs,
        amp_obs=rng.normal(size=(t, m, AMP)).astype(np.float32),
        actions=np.stack(actions),
        logp=np.stack(logp),
        task_rewards=rng.normal(size=(t, m)).astype(np.float32),
        terminations=(u > 0.9),
        timeouts=timeouts,
        timeout_obs=rng.normal(size=(int(timeouts.sum()), OBS)).astype(np.float32),
        episode_returns=np.array([1.0, 3.0], np.float32),
    )


def new_learner(cfg: Config | None = None) -> Learner:
    """Returns a toy-sized Learner (default `tiny_config()`)."""
    return Learner(cfg or tiny_config(), OBS, AMP, demo_sampler, action_dim=ACT)


def train(learner: Learner, updates: int, seq0: int = 0) -> list[dict[str, float]]:
    """Runs `updates` updates of two fresh fragments each; returns their metrics."""
    out = []
    for u in range(updates):
        for k in range(2):
            assert learner.ingest(make_fragment(learner, seq=seq0 + 2 * u + k, seed=1000 + 2 * u + k))
        assert learner.ready()
        out.append(learner.update())
    return out

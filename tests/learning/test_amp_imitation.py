"""AMP imitation alone, scaled down (issue 12): the real humanoid, the real built-in walk + idle mocap, the
style reward only (task weight 0), RSI and default starts, trained in-process through the service's path
(collect_fragment -> Learner.ingest/update). In a run this short the discriminator dominates (the style
reward falls from its untrained value as it learns to tell agent from demo), so what is asserted is the
mechanism: the discriminator separates, every PPO update starts at ratio 1 and stays inside its trust
region. (Default-start survival is not asserted here: after 20k samples the policy has left the standing
init without yet learning to balance its new motions, 3 of 8 survive 10 s.) The full 30-minute run,
judged on survival of 64 default starts and a video, is in docs/results.md."""

from __future__ import annotations

import numpy as np
import pytest

from actors.rollout import FragmentMeta, collect_fragment
from learner.learner import Learner
from physhsi.config import load_config
from physhsi.envs import demo_sampler, make_vec_env, rsi_sampler
from physhsi.models import InferencePolicy

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("one_torch_thread")]

OVERRIDES = [
    "actors.envs_per_actor=16",
    "ppo.policy_hidden=[128,64]",
    "ppo.value_hidden=[128,64]",
    "amp.disc_hidden=[128,64]",
    "ppo.batch_samples=1024",
    "ppo.minibatch_size=512",
    "ppo.epochs=3",
    "ppo.learning_rate=1e-4",
    "amp.disc_minibatch_size=512",
    "amp.demo_buffer_size=8192",
    "amp.replay_size=8192",
    "scene.train_instances=8",
]
UPDATES = 20


def test_amp_imitation_trains_consistently() -> None:
    cfg = load_config("configs/walk_imitation.yaml", OVERRIDES)
    env = make_vec_env(
        cfg.task.name, cfg, cfg.actors.envs_per_actor, seed=1, reset_state_sampler=rsi_sampler(cfg)
    )
    learner = Learner(cfg, env.obs_dim, env.amp_dim, demo_sampler(cfg))
    rng, meta = np.random.default_rng(0), FragmentMeta("a0", "i0", cfg.task.name)
    obs, steps, history, seq = env.reset(), np.zeros(env.num_envs, np.int64), [], 0
    for _ in range(UPDATES):
        policy = InferencePolicy.from_state(learner.policy_state())
        while not learner.ready():
            frag, obs = collect_fragment(env, policy, obs, cfg.ppo.horizon, seq, meta, rng, steps)
            assert learner.ingest(frag)
            seq += 1
        metrics = learner.update()
        assert metrics["clip_fraction_first"] == 0.0  # consistent old log-probs on every update
        history.append(metrics)
    last = history[-5:]
    assert np.mean([m["disc_demo_acc"] for m in last]) > 0.8  # demos told from the agent: D learns
    assert np.mean([m["disc_demo_logit"] - m["disc_agent_logit"] for m in last]) > 1.0
    assert max(m["approx_kl"] for m in history) < 0.1  # the KL-adaptive step keeps updates small
    assert all(np.isfinite(m["style_reward"]) and m["style_reward"] > 0 for m in history)

"""The vector env's one-pass step kernel agrees with the public feature, goal, reward, success and failure
functions on real MuJoCo states of every task (they share row functions; this catches a wiring slip)."""

from __future__ import annotations

import numpy as np
import pytest

from physhsi import features
from physhsi.config import Config
from physhsi.envs import make_vec_env, tasks
from physhsi.humanoid import constants


@pytest.mark.parametrize("task", ["sit", "lie", "carry"])
def test_evaluate_equals_the_public_functions(task: str) -> None:
    cfg = Config()
    env = make_vec_env(task, cfg, num_envs=6, seed=0, auto_reset=False)
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(12):  # random actions: some envs stumble, so rewards and flags vary across rows
        env.step(rng.uniform(-1, 1, (6, constants.NUM_DOFS)))
    raw, prev = env.raw, env.prev
    raw.elapsed[0] = 1  # fall test not armed yet on row 0
    raw.body_pos[1, constants.HEAD_ID, 2] = 0.01  # row 1 fallen
    raw.qvel[2, 9] = np.nan  # row 2 blown up
    raw.qpos[3, 0] += 5e3  # row 3: features beyond the clip limit
    obs, reward, success, failed = env._evaluate(raw, prev)
    want_obs = np.concatenate([raw.state(), env.task.goal(raw, None)], axis=1)
    np.testing.assert_array_equal(obs, np.clip(want_obs, -features.FEATURE_LIMIT, features.FEATURE_LIMIT))
    assert np.abs(obs[3]).max() == features.FEATURE_LIMIT
    want_reward = env.task.reward(prev, raw, env.dt, cfg).astype(np.float32)
    np.testing.assert_array_equal(reward, want_reward)
    np.testing.assert_array_equal(success, env.task.success(raw, cfg))
    want_failed = tasks.fallen(raw, cfg) | tasks.exploded(raw)
    np.testing.assert_array_equal(failed, want_failed)
    assert failed[1] and failed[2] and not tasks.fallen(raw, cfg)[0]


def test_success_rows_agree_at_the_threshold() -> None:
    cfg = Config()
    env = make_vec_env("sit", cfg, num_envs=2, seed=0, auto_reset=False)
    env.reset()
    raw = env.raw
    for i, d in enumerate((0.19, 0.21)):  # sit success radius 0.2 m
        raw.qpos[i, 0:3] = raw.targets[i, 0] + [d, 0.0, 0.0]
    _, _, success, _ = env._evaluate(raw, env.prev)
    assert success.tolist() == [True, False] == env.task.success(raw, cfg).tolist()

"""Motion library -> training wiring: per-task demos, RSI resets on real physics, observation sizes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from physhsi import features
from physhsi.config import load_config
from physhsi.envs import demo_sampler, make_vec_env, observation_dims, rsi_sampler
from physhsi.envs.motion_hooks import task_motion_library


@pytest.mark.parametrize(("task", "skill"), [("sit", "sit"), ("lie", "lie"), ("carry", "carry")])
def test_builtin_library_holds_locomotion_and_the_tasks_clips(task: str, skill: str) -> None:
    cfg = load_config("configs/smoke.yaml", [f"task.name={task}"])
    names = {e.name.split("_")[0] for e in task_motion_library(cfg).entries}
    assert skill in names and "walk" in names
    assert names <= {"idle", "walk", skill}


def test_demo_sampler_matches_the_discriminator_input_size() -> None:
    cfg = load_config("configs/smoke.yaml")
    obs_dim, amp_dim = observation_dims(cfg)
    envs = make_vec_env("sit", cfg, 1)
    assert (obs_dim, amp_dim) == (envs.obs_dim, envs.amp_dim)
    demos = demo_sampler(cfg)(64, np.random.default_rng(0))
    assert demos.shape == (64, amp_dim) and np.isfinite(demos).all()
    # object features are present in every demo (scene-conditioned discriminator)
    obj = demos[:, features.OBJ_POS.start : features.OBJ_POS.stop]
    assert (np.linalg.norm(obj, axis=1) > 0).all()


def test_rsi_resets_start_from_clip_states_and_stay_finite() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"])
    envs = make_vec_env("sit", cfg, 4, seed=2, reset_state_sampler=rsi_sampler(cfg))
    obs = envs.reset()
    heights = obs[:, features.ROOT_HEIGHT.start]
    default = make_vec_env(
        "sit", dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, rsi_prob=0.0)), 4, seed=2
    )
    default_heights = default.reset()[:, features.ROOT_HEIGHT.start]
    assert not np.allclose(heights, default_heights)  # not the default standing pose
    rng = np.random.default_rng(0)
    for _ in range(30):
        step = envs.step(rng.uniform(-0.1, 0.1, size=(4, 28)))
        assert np.isfinite(step.obs).all()


def test_no_rsi_sampler_without_rsi() -> None:
    assert rsi_sampler(load_config(overrides=["env.rsi_prob=0"])) is None

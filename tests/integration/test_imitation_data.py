"""Behaviour-cloning warm start on real physics: tracked mocap pairs, the fit, the learner hook."""

from __future__ import annotations

import numpy as np
import torch

from physhsi.config import load_config
from physhsi.envs import make_vec_env, rsi_sampler
from physhsi.envs.core import ReferenceState
from physhsi.envs.imitation_data import pose_action, tracking_pairs
from physhsi.envs.motion_hooks import observation_dims, reference_state, task_motion_library
from physhsi.humanoid import constants


def test_labels_are_the_next_clip_poses_and_observations_start_on_the_clip() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"])
    obs, act = tracking_pairs(cfg, starts=6, seed=1, steps=5, noise=0.0, envs=3)
    assert obs.shape[1] == observation_dims(cfg)[0] and act.shape == (len(obs), constants.NUM_DOFS)
    assert 6 <= len(obs) <= 6 * 5 and np.isfinite(obs).all()
    fr = task_motion_library(cfg).frames()
    clip_actions = pose_action(fr["dof_pos"])
    nearest = np.min(np.abs(act[:, None, :] - clip_actions[None]).max(-1), axis=1)
    np.testing.assert_allclose(nearest, 0.0, atol=1e-6)  # every label is a clip pose
    assert np.abs(act).max() <= 1.0


def test_next_pose_labels_track_the_clip_better_than_holding_the_pose() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"])
    library = task_motion_library(cfg)
    fr = library.frames()
    rng = np.random.default_rng(2)
    venv = make_vec_env("sit", cfg, 1, seed=2, auto_reset=False)
    core, err_track, err_hold = venv.cores[0], [], []
    while len(err_track) < 12:
        ref = reference_state(library, rng, cfg)
        g = ref.frame
        if g + 6 > fr["last"][g]:
            continue
        for labels, errs in ((pose_action(fr["dof_pos"][g + 1 : g + 6]), err_track),
                             (np.repeat(pose_action(fr["dof_pos"][g : g + 1]), 5, 0), err_hold)):  # fmt: skip
            core.sampler = lambda _rng, ref=ref: ref
            venv.reset_env(0, use_rsi=True)
            for a in labels:
                venv.step(a[None])
            errs.append(np.abs(core.data.qpos[constants.DOF_QPOS] - fr["dof_pos"][g + 5]).mean())
    assert np.median(err_track) < 0.1 and np.median(err_track) < 0.7 * np.median(err_hold)


def test_locomotion_starts_put_the_object_ahead_of_the_walk() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0", "env.min_object_distance=2.0"])
    library = task_motion_library(cfg)
    fr = library.frames()
    rng = np.random.default_rng(3)
    venv = make_vec_env("sit", cfg, 1, seed=3, auto_reset=False)
    core, cosines = venv.cores[0], []
    for _ in range(200):
        ref = reference_state(library, rng, cfg)
        g = ref.frame
        if ref.obj_bearing is None or not fr["travel"][g].any():
            continue
        core.sampler = lambda _rng, ref=ref: ref
        venv.reset_env(0, use_rsi=True)
        obj = core.data.xpos[core.slot.template.layout.object_body][:2] if core.slot else None
        assert obj is not None
        to_obj = obj - core.data.qpos[0:2]
        cosines.append(float(np.dot(to_obj, fr["travel"][g]) / np.linalg.norm(to_obj)))
    assert len(cosines) > 10 and min(cosines) > np.cos(np.deg2rad(25.0))


def test_object_bearing_fixes_the_random_placement() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"])
    venv = make_vec_env("sit", cfg, 1, seed=4, auto_reset=False, reset_state_sampler=rsi_sampler(cfg))
    core = venv.cores[0]
    base = ReferenceState(np.array([0.0, 0.0, 0.9]), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3),
                          constants.ACTION_OFFSET.copy() * 0, np.zeros(constants.NUM_DOFS), obj_bearing=1.2)  # fmt: skip
    core.sampler = lambda _rng: base
    for _ in range(3):
        venv.reset_env(0, use_rsi=True)
        obj = core.data.xpos[core.slot.template.layout.object_body][:2]  # type: ignore[union-attr]
        v = obj - core.data.qpos[0:2]
        assert abs(np.arctan2(v[1], v[0]) - 1.2) < 1e-6


def test_warm_start_makes_the_fresh_policy_imitate() -> None:
    from learner.service.core_factory import learner_core

    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0", "ppo.bc_starts=12", "ppo.bc_epochs=30"])
    obs, act = tracking_pairs(cfg, starts=12, seed=cfg.env.seed)
    obs_dim, amp_dim = observation_dims(cfg)
    plain, _ = learner_core(load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"]), obs_dim, amp_dim, False)
    warm, _ = learner_core(cfg, obs_dim, amp_dim, False)
    with torch.no_grad():
        err_plain = torch.mean((plain.nets.policy(torch.as_tensor(obs)) - torch.as_tensor(act)) ** 2)
        err_warm = torch.mean((warm.nets.policy(torch.as_tensor(obs)) - torch.as_tensor(act)) ** 2)
    assert float(err_warm) < 0.3 * float(err_plain)
    assert torch.equal(warm.nets.policy.log_std, plain.nets.policy.log_std)  # exploration untouched

"""The tracking term on real physics: reference starts that follow their clip earn it, default starts don't."""

from __future__ import annotations

import numpy as np

from physhsi.config import load_config
from physhsi.envs import make_vec_env, rsi_sampler
from physhsi.envs.imitation_data import pose_action
from physhsi.envs.motion_hooks import reference_tracks, task_motion_library

ENVS, STEPS = 8, 6


def _bonus_per_step(cfg, follow_clip: bool, use_rsi: bool) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Returns the mean env reward with tracking minus without, per env [ENVS], over STEPS steps."""
    tracks = reference_tracks(cfg)
    assert tracks is not None
    dof_pos = task_motion_library(cfg).frames()["dof_pos"]
    out = []
    for tracking in (tracks, None):
        venv = make_vec_env(
            "sit",
            cfg,
            ENVS,
            seed=5,
            reset_state_sampler=rsi_sampler(cfg),
            tracking=tracking,
            auto_reset=False,
        )
        venv.reset(use_rsi=use_rsi)
        start = venv.ref_frame.copy()
        total = np.zeros(ENVS)
        for k in range(STEPS):
            nxt = np.minimum(np.maximum(start, 0) + k + 1, tracks.last[np.maximum(start, 0)])
            act = pose_action(dof_pos[nxt]) if follow_clip else pose_action(np.zeros((ENVS, 28)))
            total += venv.step(act).reward
        out.append(total / STEPS)
    return out[0] - out[1]


def test_following_the_clip_earns_more_tracking_reward_than_holding_still() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0", "task.tracking_weight=1.0"])
    follow = _bonus_per_step(cfg, follow_clip=True, use_rsi=True)
    hold = _bonus_per_step(cfg, follow_clip=False, use_rsi=True)
    assert np.all(follow > 0.0) and np.all(follow <= 1.0 + 1e-6)
    assert follow.mean() > hold.mean() + 0.1


def test_default_starts_get_no_tracking_reward() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=1.0", "task.tracking_weight=1.0"])
    np.testing.assert_allclose(_bonus_per_step(cfg, follow_clip=False, use_rsi=False), 0.0, atol=1e-6)


def test_no_tracking_without_its_weight() -> None:
    assert reference_tracks(load_config("configs/smoke.yaml", ["env.rsi_prob=1.0"])) is None

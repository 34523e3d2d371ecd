"""A simulation that blows up ends its episode as a failure (MuJoCo's automatic reset is detected)."""

from __future__ import annotations

import numpy as np

from physhsi.config import load_config
from physhsi.envs import make_vec_env
from physhsi.humanoid import constants


def test_blown_up_velocities_end_the_episode_and_normal_steps_do_not() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=0"])
    venv = make_vec_env("sit", cfg, 2, seed=0, auto_reset=False)
    venv.reset()
    stand = np.tile(constants.standing_action(), (2, 1)).astype(np.float32)
    for _ in range(3):
        out = venv.step(stand)
        assert not out.terminated.any() and not venv.diverged.any()
    core = venv.cores[1]
    core.data.qvel[6:] = 1e12  # beyond MuJoCo's velocity limit: it warns and resets the state
    out = venv.step(stand)
    assert np.isfinite(core.data.qpos).all()  # MuJoCo reset it: only the reset itself gives it away
    assert venv.diverged[1] and out.terminated[1]
    assert not venv.diverged[0] and not out.terminated[0]


def test_a_blow_up_below_mujocos_limit_ends_the_episode_inside_the_wire_limits() -> None:
    # Seen in a training run: a state with |obs| = 4.3e5 (MuJoCo resets only at 1e10) got the actor's
    # fragment stream rejected by the learner (service.max_abs_obs = 1e4).
    from physhsi import features
    from physhsi.envs import tasks

    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=0"])
    venv = make_vec_env("sit", cfg, 2, seed=0)
    venv.reset()
    stand = np.tile(constants.standing_action(), (2, 1)).astype(np.float32)
    venv.cores[1].data.qvel[0:3] = [3e4, 0.0, 0.0]  # 30 km/s: finite, far below MuJoCo's 1e10
    out = venv.step(stand)
    assert out.terminated.tolist() == [False, True]
    for field in (out.obs, out.amp_obs, out.final_obs):
        assert np.abs(field).max() <= features.FEATURE_LIMIT < cfg.service.max_abs_obs
    assert np.abs(out.obs[1]).max() < 50.0  # env 1 was reset to a fresh episode
    raw = venv.raw.copy()
    raw.qvel[0, 7] = np.nan
    assert tasks.exploded(raw).tolist() == [True, False]

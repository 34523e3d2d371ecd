"""A simulation that blows up ends its episode as a failure (MuJoCo's automatic reset is detected)."""

from __future__ import annotations

import numpy as np

from physhsi.config import load_config
from physhsi.envs import make_vec_env
from physhsi.humanoid import constants as C


def test_blown_up_velocities_end_the_episode_and_normal_steps_do_not() -> None:
    cfg = load_config("configs/smoke.yaml", ["env.rsi_prob=0"])
    venv = make_vec_env("sit", cfg, 2, seed=0, auto_reset=False)
    venv.reset()
    stand = np.tile(C.standing_action(), (2, 1)).astype(np.float32)
    for _ in range(3):
        out = venv.step(stand)
        assert not out.terminated.any() and not any(c.diverged for c in venv.cores)
    core = venv.cores[1]
    core.data.qvel[6:] = 1e12  # beyond MuJoCo's velocity limit: it warns and resets the state
    out = venv.step(stand)
    assert np.isfinite(core.data.qpos).all()  # MuJoCo reset it: only the reset itself gives it away
    assert core.diverged and out.terminated[1]
    assert not venv.cores[0].diverged and not out.terminated[0]

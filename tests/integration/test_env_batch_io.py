"""The compiled batch I/O of the vector env against MuJoCo's own arrays (real physics), and the episode
bookkeeping kernel against its definition."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from physhsi.config import Config
from physhsi.envs import make_vec_env
from physhsi.envs.batch_io import finish_step
from physhsi.humanoid import constants


@pytest.mark.parametrize("task", ["sit", "carry"])
def test_gather_reads_every_env_exactly_as_mujoco_has_it(task: str) -> None:
    env = make_vec_env(task, Config(), num_envs=3, seed=1)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, (3, constants.NUM_DOFS)))
    raw = env.raw
    for i, core in enumerate(env.cores):
        d, lay = core.data, core.scene.template.layout
        np.testing.assert_array_equal(raw.qpos[i], d.qpos[: constants.HUMANOID_NQ])
        np.testing.assert_array_equal(raw.qvel[i], d.qvel[: constants.HUMANOID_NV])
        np.testing.assert_array_equal(raw.body_pos[i], d.xpos[1 : 1 + constants.NUM_BODIES])
        np.testing.assert_array_equal(raw.obj_pos[i], d.xpos[lay.object_body])
        np.testing.assert_array_equal(raw.obj_quat[i], d.xquat[lay.object_body])
        want = d.qvel[lay.object_dof : lay.object_dof + 6] if lay.object_dof >= 0 else np.zeros(6)
        np.testing.assert_array_equal(raw.obj_qvel[i], want)
        assert raw.elapsed[i] == 5
    # Body poses are those of the current qpos (the step refreshes kinematics after the substeps).
    d = env.cores[0].data
    xpos = d.xpos.copy()
    mujoco.mj_kinematics(env.cores[0].model, d)
    np.testing.assert_array_equal(d.xpos, xpos)


def test_put_ctrl_writes_pd_targets_and_refuses_a_nan_action_untouched() -> None:
    env = make_vec_env("sit", Config(), num_envs=2, seed=0)
    env.reset()
    a = np.array([np.linspace(-2, 2, constants.NUM_DOFS), np.zeros(constants.NUM_DOFS)], np.float32)
    env._views.put_ctrl(a)
    want = constants.ACTION_OFFSET + constants.ACTION_SCALE * np.clip(a.astype(np.float64), -1, 1)
    np.testing.assert_allclose(env.cores[0].data.ctrl, want[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(env.cores[1].data.ctrl, want[1], rtol=0, atol=1e-12)
    before = [c.data.ctrl.copy() for c in env.cores]
    bad = np.zeros((2, constants.NUM_DOFS))
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"env indices \[1\]"):
        env.step(bad)
    for core, ctrl in zip(env.cores, before, strict=True):
        np.testing.assert_array_equal(core.data.ctrl, ctrl)  # nothing written, env 0's either
    with pytest.raises(ValueError, match=r"expected shape \[2, 28\]"):
        env.step(np.zeros((3, constants.NUM_DOFS)))


def test_finish_step_books_returns_truncation_and_the_history() -> None:
    m, h, d = 3, 2, 114
    history = np.arange(m * h * d, dtype=np.float32).reshape(m, h, d)
    old_newest = history[:, -1].copy()
    state = np.full((m, d + 5), -1.0, np.float32)  # obs rows: state then goal columns
    reward = np.array([1.0, 2.0, 3.0], np.float32)
    success = np.array([False, True, False])
    terminated = np.array([True, False, False])
    elapsed = np.array([10, 10, 9])
    returns, succeeded = np.array([0.5, 0.0, 0.0]), np.array([True, False, False])
    amp, trunc = np.empty((m, h * d), np.float32), np.empty(m, bool)
    ep_ret, ep_suc = np.empty(m, np.float32), np.empty(m, np.float32)
    args = (returns, succeeded, history, amp, trunc, ep_ret, ep_suc)
    assert finish_step(state, reward, success, terminated, elapsed, 10, *args)
    assert trunc.tolist() == [False, True, False]  # env 0 failed at the limit: terminated, not truncated
    np.testing.assert_allclose(returns, [1.5, 2.0, 3.0])
    assert ep_ret.tolist() == [1.5, 2.0, 0.0] and ep_suc.tolist() == [1.0, 1.0, 0.0]
    np.testing.assert_array_equal(history[:, 0], old_newest)  # shifted: oldest first
    np.testing.assert_array_equal(history[:, 1], state[:, :d])
    np.testing.assert_array_equal(amp, history.reshape(m, -1))
    assert not finish_step(state, reward, success, np.zeros(m, bool), elapsed - 5, 10, *args)

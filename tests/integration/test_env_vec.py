"""The vector env: batched stepping, auto-reset semantics, fragment fields, no recompiling resets, RSI."""

from __future__ import annotations

import numpy as np
import pytest

from physhsi import features, fragment
from physhsi.config import Config
from physhsi.config.schema import EnvConfig, TaskConfig
from physhsi.envs import make_vec_env, scene_model
from physhsi.envs.core import ReferenceState
from physhsi.humanoid import constants, mjcf


def _cfg(seconds: float = 0.4) -> Config:
    return Config(task=TaskConfig(episode_seconds=seconds))


def test_auto_reset_returns_final_obs_and_next_first_obs() -> None:
    env = make_vec_env("sit", _cfg(0.4), num_envs=3, seed=5)  # 12 control steps per episode
    obs = env.reset()
    assert obs.shape == (3, 141)
    a = np.tile(constants.standing_action(), (3, 1))
    for _ in range(12):
        r = env.step(a)
    assert r.truncated.all() and not r.terminated.any()
    # final_obs is where the step went; obs is the first obs of the next episode (standing at the origin)
    assert not np.allclose(r.final_obs, r.obs)
    np.testing.assert_allclose(r.obs[:, features.ROOT_LINVEL], 0.0, atol=1e-6)
    np.testing.assert_array_equal(env.raw.elapsed, 0)
    assert np.all(r.episode_return > 0) and r.episode_return.dtype == np.float32
    assert r.amp_obs.shape == (3, 2 * 114)
    np.testing.assert_array_equal(r.amp_obs[:, 114:], r.final_obs[:, :114])  # transition ends at s_{t+1}
    r2 = env.step(a)
    # after reset the history restarts from the reset state, not the previous episode
    np.testing.assert_array_equal(r2.amp_obs[:, :114], r.obs[:, :114])
    assert not r2.done.any() and np.all(r2.episode_return == 0)


def test_builds_a_valid_fragment() -> None:
    m, t_len = 2, 16
    env = make_vec_env("carry", _cfg(0.3), num_envs=m, seed=1)
    obs = [env.reset()]
    keys = ("amp_obs", "reward", "terminated", "truncated")
    cols: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    timeout_obs, returns, actions = [], [], []
    rng = np.random.default_rng(0)
    for _ in range(t_len):
        a = np.tile(constants.standing_action(), (m, 1)) + 0.05 * rng.normal(size=(m, 28))
        r = env.step(a)
        actions.append(a)
        obs.append(r.obs)
        for k in keys:
            cols[k].append(getattr(r, k))
        timeout_obs.extend(r.final_obs[r.truncated])
        returns.extend(r.episode_return[r.done])
    frag = fragment.Fragment(
        actor_id="a0",
        incarnation="i",
        seq=0,
        policy_version=0,
        task="carry",
        obs=np.array(obs, np.float32),
        amp_obs=np.array(cols["amp_obs"], np.float32),
        actions=np.array(actions, np.float32),
        logp=np.zeros((t_len, m), np.float32),
        task_rewards=np.array(cols["reward"], np.float32),
        terminations=np.array(cols["terminated"]),
        timeouts=np.array(cols["truncated"]),
        timeout_obs=np.array(timeout_obs, np.float32).reshape(-1, env.obs_dim),
        episode_returns=np.array(returns, np.float32),
    )
    frag.validate(obs_dim=114 + 33, amp_dim=228)
    assert frag.timeouts.sum() == m  # 9-step episodes: one timeout per env in 16 steps
    assert frag.timeouts[8].all() and len(frag.episode_returns) == m


def test_resets_never_recompile_and_envs_have_own_objects(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = Config(env=EnvConfig(scene_pool_size=3), task=TaskConfig(episode_seconds=0.1))
    env = make_vec_env("sit", cfg, num_envs=4, seed=2)
    compiled = []
    real = mjcf.compile_model

    def counting_compile(*args: object, **kwargs: object) -> object:
        compiled.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(scene_model.mjcf, "compile_model", counting_compile)
    env.reset()
    names, models = set(), set()
    for _ in range(30):  # 3-step episodes: 10 resets per env
        env.step(np.tile(constants.standing_action(), (4, 1)))
        for core in env.cores:
            names.add(core.scene.template.obj.name)
            models.add(id(core.model))
    assert compiled == []
    assert len(names) == 3 and len({id(t.model) for t in env.templates}) == 3
    assert len(models) >= 4  # private copies per env, never the shared template
    assert not any(id(t.model) in models for t in env.templates)


def test_reference_state_init_and_history() -> None:
    dof = np.zeros(28)
    dof[constants.DOF_INDEX["right_knee"]] = 0.4
    hist = np.full((1, 114), 0.5, np.float32)

    def sampler(rng: np.random.Generator) -> ReferenceState:
        return ReferenceState(
            root_pos=np.array([1.0, 2.0, 0.95]),
            root_quat=np.array([1.0, 0.0, 0.0, 0.0]),
            root_linvel=np.array([1.0, 0.0, 0.0]),
            root_angvel=np.array([0.0, 0.0, 0.5]),
            dof_pos=dof,
            dof_vel=np.zeros(28),
            obj_pos=np.array([3.0, 2.0, 0.0]),
            obj_quat=np.array([1.0, 0.0, 0.0, 0.0]),
            amp_history=hist,
        )

    cfg = Config(env=EnvConfig(rsi_prob=1.0))
    env = make_vec_env("sit", cfg, num_envs=2, seed=0, reset_state_sampler=sampler)
    obs = env.reset()
    np.testing.assert_allclose(obs[:, features.ROOT_HEIGHT], 0.95, atol=1e-6)
    np.testing.assert_allclose(obs[:, features.ROOT_LINVEL], [[1.0, 0.0, 0.0]] * 2, atol=1e-6)
    np.testing.assert_allclose(obs[:, features.ROOT_ANGVEL], [[0.0, 0.0, 0.5]] * 2, atol=1e-6)
    np.testing.assert_allclose(obs[:, features.OBJ_POS], [[2.0, 0.0, -0.95]] * 2, atol=1e-6)
    assert obs[0, features.JOINT_ROT][6 * 3 + 1 + 6 + 1 + 6] == pytest.approx(0.4)  # right knee
    np.testing.assert_array_equal(env.history[:, 0], 0.5)  # back-filled from the reference
    obs_default = env.reset(use_rsi=False)
    np.testing.assert_allclose(obs_default[:, features.ROOT_HEIGHT], constants.ROOT_HEIGHT, atol=1e-6)


def test_unstable_simulation_ends_the_episode_as_a_failure() -> None:
    from physhsi.config import load_config
    from physhsi.envs import make_vec_env

    envs = make_vec_env("sit", load_config("configs/smoke.yaml"), 2, seed=0)
    envs.reset()
    envs.cores[0].data.qvel[:] = np.nan  # what a blown-up integration leaves behind
    step = envs.step(np.zeros((2, 28)))
    assert step.terminated.tolist() == [True, False]
    assert np.isfinite(step.obs).all()  # env 0 was reset to a fresh episode


def test_physics_threads_give_the_same_trajectories_as_one_thread() -> None:
    from physhsi.config import load_config
    from physhsi.envs import make_vec_env

    runs = []
    for threads in (1, 3):
        cfg = load_config("configs/smoke.yaml", [f"env.physics_threads={threads}", "env.rsi_prob=0"])
        envs = make_vec_env("sit", cfg, 5, seed=7)
        assert (envs._pool is None) == (threads == 1)
        envs.reset()
        rng = np.random.default_rng(0)
        obs = [envs.step(rng.uniform(-0.3, 0.3, size=(5, 28))).obs for _ in range(25)]
        runs.append(np.stack(obs))
    np.testing.assert_array_equal(runs[0], runs[1])

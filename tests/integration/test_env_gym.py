"""The gymnasium env on real MuJoCo physics: check_env, determinism, observations vs the simulator."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from physhsi import features
from physhsi import geometry as geo
from physhsi.config import Config
from physhsi.envs import make_env
from physhsi.humanoid import constants

TASK_NAMES = ["sit", "lie", "carry", "carry_weights"]


@pytest.mark.parametrize("task", TASK_NAMES)
def test_check_env_with_offscreen_render(task: str) -> None:
    env = make_env(task, Config(), render_mode="rgb_array", width=96, height=64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium warns about unbounded obs boxes; ours are unbounded
        check_env(env, skip_render_check=False)
    env.reset(seed=1)
    frame = env.render()
    assert frame is not None and frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    env.close()


def _rollout(task: str, seed: int, steps: int = 40) -> tuple[np.ndarray, np.ndarray]:
    env = make_env(task, Config())
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    traj, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(constants.standing_action() + 0.3 * rng.normal(size=28))
        traj.append(obs)
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
    return np.array(traj), np.array(rewards)


@pytest.mark.parametrize("task", ["sit", "carry"])
def test_same_seed_same_trajectory(task: str) -> None:
    a, ra = _rollout(task, 7)
    b, rb = _rollout(task, 7)
    c, _ = _rollout(task, 8)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a[0], c[0])  # the initial state is randomized by the seed


def test_observation_matches_simulator_state() -> None:
    env = make_env("sit", Config())
    env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(constants.standing_action())
    d = env.core.data
    root_q = d.qpos[3:7]
    assert obs.shape == (114 + 27,) and obs.dtype == np.float32
    assert obs[features.ROOT_HEIGHT][0] == pytest.approx(d.qpos[2], abs=1e-6)
    inv = geo.heading_quat_inv(root_q)
    np.testing.assert_allclose(obs[features.ROOT_LINVEL], geo.quat_rotate(inv, d.qvel[0:3]), atol=1e-5)
    np.testing.assert_allclose(obs[features.DOF_VEL], d.qvel[6:34], atol=1e-4)
    rhand = d.xpos[1 + constants.BODY_INDEX["right_hand"]]
    np.testing.assert_allclose(
        obs[features.KEY_POS][0:3], geo.quat_rotate(inv, rhand - d.qpos[0:3]), atol=1e-5
    )
    # the sit target in the goal = the object's sit target mapped by the object pose
    core = env.core
    body = core.scene.template.layout.object_body
    tar = d.xpos[body] + geo.quat_rotate(d.xquat[body], core.obj_targets_local[0])
    goal = obs[114:]
    np.testing.assert_allclose(goal[features.SIT_TARGET], geo.quat_rotate(inv, tar - d.qpos[0:3]), atol=1e-5)


def test_object_distance_and_scale_at_reset() -> None:
    env = make_env("sit", Config())
    dists, scales = [], []
    for s in range(12):
        env.reset(seed=s)
        core = env.core
        body = core.scene.template.layout.object_body
        dists.append(np.linalg.norm(core.data.xpos[body][:2] - core.data.qpos[0:2]))
        scales.append(core.scene.scaler.scale)
    assert min(dists) >= 1.0 and max(dists) <= 10.0 + 1.5
    assert min(scales) >= 0.8 and max(scales) <= 1.2 and np.std(scales) > 0.02


def test_nan_action_is_a_clear_error() -> None:
    env = make_env("lie", Config())
    env.reset(seed=0)
    bad = constants.standing_action()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(27))


def test_fall_terminates_and_timeout_truncates() -> None:
    from physhsi.config.schema import TaskConfig

    env = make_env("sit", Config())
    env.reset(seed=0)
    limp = -np.sign(
        constants.ACTION_OFFSET + 1e-9
    )  # knees/elbows driven to their limits: the character collapses
    limp[:] = 0.0
    limp[constants.DOF_INDEX["right_knee"]] = limp[constants.DOF_INDEX["left_knee"]] = 1.0
    term = trunc = False
    for _ in range(150):
        _, _, term, trunc, info = env.step(limp)
        if term or trunc:
            break
    assert term and not trunc and "episode_return" in info
    short = make_env("sit", Config(task=TaskConfig(episode_seconds=0.5)))
    short.reset(seed=0)
    flags = [short.step(constants.standing_action())[2:4] for _ in range(15)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])

"""The evaluation runner's success / precision logic on real MuJoCo states of the real env.

States are placed kinematically (qpos + mj_forward) at known distances from the targets, then read
back through `VecEnv.gather` (the same compiled gather a step ends with), as the runner reads them.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from physhsi.config import load_config
from physhsi.envs.tasks import get_task
from physhsi.envs.vec_env import VecEnv
from physhsi.evaluation import runner
from physhsi.humanoid import constants

SMOKE_TINY = ["scene.test_sit_instances=2", "scene.test_lie_instances=2"]


def _env(task: str, n: int, seconds: float = 2.0, perturb: str = "none") -> VecEnv:
    cfg = runner.eval_config(load_config("configs/smoke.yaml", SMOKE_TINY), task, seconds)
    spec = get_task(task)
    pert = runner.perturb_config(perturb)
    templates = runner.eval_templates(spec, cfg, "test", pert)
    return VecEnv(spec, cfg, n, seed=0, perturb=pert, templates=templates, auto_reset=False)


def _horizontal(rng: np.random.Generator) -> np.ndarray:
    ang = rng.uniform(-np.pi, np.pi)
    return np.array([np.cos(ang), np.sin(ang), 0.0])


def _settle(env: VecEnv, i: int) -> None:
    """Zeroes env i's velocities, recomputes its kinematics and gathers its state as a step would."""
    core = env.cores[i]
    core.data.qvel[:] = 0.0
    mujoco.mj_forward(core.model, core.data)
    env.gather(np.array([i]))


def _place_root(env: VecEnv, i: int, pos: np.ndarray) -> None:
    """Moves env i's root (the pelvis) to `pos` (world)."""
    env.cores[i].data.qpos[0:3] = pos
    _settle(env, i)


def _place_box(env: VecEnv, i: int, centre: np.ndarray) -> None:
    """Moves the free box so that its bounding-box centre is at `centre` (world)."""
    core = env.cores[i]
    adr = core.scene.template.layout.object_qpos
    offset = env.raw.box_center()[i] - core.data.qpos[adr : adr + 3]
    core.data.qpos[adr : adr + 3] = centre - offset
    _settle(env, i)


@pytest.mark.parametrize(
    ("task", "place"),
    [
        pytest.param("sit", _place_root, id="sit-root-within-020"),
        pytest.param("carry", _place_box, id="carry-box-centre-within-020"),
    ],
)
def test_success_at_019_not_021(
    rng: np.random.Generator, task: str, place: Callable[[VecEnv, int, np.ndarray], None]
) -> None:
    """Sit succeeds with the root, carry with the box centre, within 0.20 m of the target."""
    env = _env(task, 2)
    runner.reset_trials(env, [0, 1], seed=0)
    for i, d in enumerate([0.19, 0.21]):
        place(env, i, env.cores[i].targets_world[0] + d * _horizontal(rng))
    success, precision = runner.success_and_precision(env.task, env.raw)
    assert success.tolist() == [True, False]
    # The read-back distance is the placed one (for sit: the pelvis body origin is the root).
    np.testing.assert_allclose(precision, [0.19, 0.21], atol=1e-9)
    np.testing.assert_allclose(env.raw.body_pos[:, constants.PELVIS_ID], env.raw.root_pos, atol=1e-9)


def test_lie_needs_hip_and_head_within_030(rng: np.random.Generator) -> None:
    env = _env("lie", 3)
    runner.reset_trials(env, [0, 1, 2], seed=0)
    cases = [(0.29, 0.29), (0.29, 0.31), (0.31, 0.10)]  # (hip, head) distances
    for i, (d_hip, d_head) in enumerate(cases):
        core = env.cores[i]
        _place_root(env, i, core.targets_world[0] + d_hip * _horizontal(rng))
        # The head follows the pose; move the head target (an episode constant) to the wanted distance.
        core.targets_world[1] = core.data.xpos[1 + constants.HEAD_ID] + d_head * _horizontal(rng)
        core.write_episode(env.raw, i)
    success, precision = runner.success_and_precision(env.task, env.raw)
    assert success.tolist() == [True, False, False]
    np.testing.assert_allclose(precision, [0.5 * (h + d) for h, d in cases], atol=1e-9)


def test_run_batch_keeps_the_first_success(rng: np.random.Generator) -> None:
    """A scripted 'policy' teleports box 0 near its target, later closer; box 1 stays 0.35 m away."""
    env = _env("carry", 2)
    calls = {"n": 0}
    stand = np.tile(constants.standing_action(), (2, 1))

    def scripted(obs: np.ndarray) -> np.ndarray:
        k = calls["n"]
        calls["n"] += 1
        if k == 1:
            _place_box(env, 0, env.cores[0].targets_world[0] + 0.10 * _horizontal(rng))
            _place_box(env, 1, env.cores[1].targets_world[0] + 0.35 * _horizontal(rng))
        if k == 3:
            _place_box(env, 0, env.cores[0].targets_world[0])
        return stand

    results = runner.run_batch(env, scripted, [0, 1], seed=0)
    # Teleported before the 2nd step: success observed after step 2; the later, closer box is ignored.
    assert results[0].success and results[0].time_s == pytest.approx(2 * env.dt)
    assert 0.07 < results[0].precision_m < 0.13
    assert not results[1].success and np.isnan(results[1].time_s)


def test_trials_are_independent_of_batching() -> None:
    """Trial t starts from the same state whether it runs in a batch of 4 or of 2."""
    a = runner.reset_trials(_env("sit", 4), [0, 1, 2, 3], seed=7)
    b = runner.reset_trials(_env("sit", 2), [2, 3], seed=7)
    np.testing.assert_array_equal(a[2:], b)
    assert not np.array_equal(a[0], a[1])  # different trials differ
    c = runner.reset_trials(_env("sit", 2), [2, 3], seed=8)
    assert not np.array_equal(b, c)


def test_default_reset_protocol_distances_and_scales() -> None:
    """No RSI: standing at the origin, object 1-10 m away, scale in 0.8-1.2 (bbox vs scale-1 bbox)."""
    env = _env("sit", 8)
    runner.reset_trials(env, list(range(8)), seed=3)
    raw = env.raw
    assert np.allclose(raw.root_pos[:, :2], 0.0) and np.all(raw.qpos[:, constants.DOF_QPOS] == 0.0)
    dist = np.linalg.norm(raw.obj_pos[:, :2], axis=1)
    assert np.all(dist >= 1.0 - 1e-9) and np.all(dist <= 10.0 + 2.0)  # + clearance for large objects
    for i, core in enumerate(env.cores):
        obj = core.scene.template.obj
        scale = (raw.bbox_hi[i] - raw.bbox_lo[i]) / (np.asarray(obj.bbox_max) - np.asarray(obj.bbox_min))
        assert np.allclose(scale, scale[0]) and 0.8 <= scale[0] <= 1.2


def test_falls_and_survival_time_are_reported() -> None:
    env = _env("sit", 4, seconds=3.0)
    stand = constants.standing_action()

    def policy(obs: np.ndarray) -> np.ndarray:  # envs 0-1 hold the standing pose, 2-3 go limp at zero
        out = np.zeros((len(obs), constants.NUM_DOFS), np.float32)
        out[:2] = stand
        return out

    results = runner.run_batch(env, policy, [0, 1, 2, 3], seed=0)
    assert [r.fell for r in results] == [False, False, True, True]
    assert [r.survival_s for r in results[:2]] == [3.0, 3.0]  # the time limit
    assert all(0.1 < r.survival_s < 2.0 for r in results[2:])  # a zero action falls within ~1 s
    # standing still: the closest approach is the start distance (1-10 m); nobody gets nearer than 0.2 m
    start = np.array([r.start_distance_m for r in results])
    closest = np.array([r.closest_distance_m for r in results])
    assert np.all((start > 0.5) & (start < 12.0)) and np.all(closest <= start) and np.all(closest > 0.2)
    assert np.allclose(closest[:2], start[:2], atol=0.15)

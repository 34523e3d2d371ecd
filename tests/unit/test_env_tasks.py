"""Task registry, termination rules and episode lengths on hand-built RawBatch rows."""

from __future__ import annotations

import numpy as np
import pytest

from physhsi.config import Config
from physhsi.config.schema import TaskConfig
from physhsi.envs import make_env, tasks
from physhsi.envs.raw_batch import RawBatch
from physhsi.errors import ConfigError
from physhsi.humanoid import constants
from physhsi.humanoid.kinematics import forward_kinematics


def _standing_batch(m: int = 1) -> RawBatch:
    b = RawBatch.zeros(m)
    b.qpos[:, 2] = constants.ROOT_HEIGHT
    pos, _ = forward_kinematics(b.qpos[:, 0:3], b.qpos[:, 3:7], b.qpos[:, 7:])
    b.body_pos[:] = pos
    b.elapsed[:] = 5
    return b


def test_unknown_task_lists_valid_names() -> None:
    with pytest.raises(ConfigError, match="sit, lie, carry, carry_weights"):
        tasks.get_task("dance")
    with pytest.raises(ConfigError):
        make_env("dance", Config())


def test_episode_lengths() -> None:
    cfg = Config()
    assert tasks.episode_steps(tasks.get_task("sit"), cfg) == 300
    assert tasks.episode_steps(tasks.get_task("carry"), cfg) == 450
    short = Config(task=TaskConfig(episode_seconds=2.0))
    assert tasks.episode_steps(tasks.get_task("lie"), short) == 60


def test_fall_rule_exempts_feet_and_hands_and_first_step() -> None:
    cfg = Config()
    b = _standing_batch(3)
    b.body_pos[1, constants.BODY_INDEX["right_hand"], 2] = 0.05  # a hand on the floor is allowed
    b.body_pos[2, constants.BODY_INDEX["head"], 2] = 0.15  # a head on the floor is a fall
    assert tasks.fallen(b, cfg).tolist() == [False, False, True]
    b.elapsed[2] = 1  # never on the first step
    assert not tasks.fallen(b, cfg)[2]


def test_box_failure_only_after_lift_or_kick() -> None:
    cfg = Config()
    b = _standing_batch(4)
    b.bbox_lo[:] = [-0.25, -0.175, 0.0]
    b.bbox_hi[:] = [0.25, 0.175, 0.3]
    b.obj_pos[:] = [2.0, 0.0, 0.0]  # resting on the floor, bottom at z=0
    b.targets[:, 0] = [6.0, 0.0, 0.15]
    b.obj_qvel[3, 0] = 2.0  # row 3 slides fast along the floor (kicked)
    lifted = np.array([False, True, False, False])
    assert tasks.box_low(b, cfg).all()
    assert tasks.box_failure(b, cfg, lifted).tolist() == [False, True, False, True]
    b.obj_pos[1] = [5.8, 0.0, 0.0]  # put down next to the target: fine
    assert not tasks.box_failure(b, cfg, lifted)[1]
    b.obj_pos[2, 2] = 0.6  # held high
    assert not tasks.box_low(b, cfg)[2]


def test_success_uses_paper_thresholds() -> None:
    cfg = Config()
    b = _standing_batch(2)
    b.targets[0, 0] = b.qpos[0, 0:3] + [0.15, 0, 0]
    b.targets[1, 0] = b.qpos[1, 0:3] + [0.25, 0, 0]
    assert tasks.get_task("sit").success(b, cfg).tolist() == [True, False]
    head = b.body_pos[:, constants.HEAD_ID]
    b.targets[:, 1] = head + np.array([0.0, 0.28, 0.0])
    assert tasks.get_task("lie").success(b, cfg).tolist() == [True, True]

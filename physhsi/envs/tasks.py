"""The task registry: sit, lie, carry, carry_weights. Goal features, reward, success and failure per task.

A `TaskSpec` is plain data plus pure batched functions over a `RawBatch`; the env and vector env are the
same for every task. Early termination (paper section 6): from the second control step on, any body other
than the feet and hands below `cfg.env.termination_height`; in carry also a dropped or kicked box (see
`box_failure`). Success follows paper section 7.1 (sit hip < 0.2 m, lie hip and head < 0.3 m, carry box
< 0.2 m from the target).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from physhsi import features
from physhsi.config import Config
from physhsi.envs import rewards, step_kernel
from physhsi.envs.raw_batch import RawBatch
from physhsi.envs.step_kernel import LIE_SUCCESS, MAX_SPEED
from physhsi.errors import ConfigError
from physhsi.humanoid import constants

BOX_KICK_SPEED = 1.0  # m/s, horizontal box speed that counts as kicked while the box is low


def _sit_goal(b: RawBatch, out: np.ndarray | None = None) -> np.ndarray:
    return features.goal_features(b.root_pos, b.root_quat, b.targets[:, :1], b.corners(), out=out)


def _lie_goal(b: RawBatch, out: np.ndarray | None = None) -> np.ndarray:
    return features.goal_features(b.root_pos, b.root_quat, b.targets[:, :2], b.corners(), out=out)


def _carry_goal(b: RawBatch, out: np.ndarray | None = None) -> np.ndarray:
    velocities = b.obj_velocities_world()
    return features.goal_features(b.root_pos, b.root_quat, b.targets[:, :1], b.corners(), velocities, out)


def _approach(prev: RawBatch, b: RawBatch, dt: float, cfg: Config) -> rewards.Approach:
    """Returns the walk-to-the-object inputs of the sit and lie rewards (goal: the object origin)."""
    return rewards.Approach(
        b.root_pos, prev.root_pos, b.root_quat, b.obj_pos, dt, cfg.task.target_speed, cfg.task.progress_weight
    )


def _sit_reward(prev: RawBatch, b: RawBatch, dt: float, cfg: Config) -> np.ndarray:
    return rewards.sit_reward(_approach(prev, b, dt, cfg), b.targets[:, 0])


def _lie_reward(prev: RawBatch, b: RawBatch, dt: float, cfg: Config) -> np.ndarray:
    head = b.body_pos[:, constants.HEAD_ID]
    return rewards.lie_reward(_approach(prev, b, dt, cfg), head, b.targets[:, 0], b.targets[:, 1])


def _carry_reward(prev: RawBatch, b: RawBatch, dt: float, cfg: Config) -> np.ndarray:
    return rewards.carry_reward(
        root_pos=b.root_pos,
        prev_root_pos=prev.root_pos,
        hand_pos=b.body_pos[:, list(constants.HAND_IDS)],
        box_pos=b.box_center(),
        prev_box_pos=prev.box_center(),
        box_rest_z=0.5 * (b.bbox_hi[:, 2] - b.bbox_lo[:, 2]),
        target=b.targets[:, 0],
        dt=dt,
        target_speed=cfg.task.target_speed,
    )


def _sit_success(b: RawBatch, cfg: Config) -> np.ndarray:
    return rewards.sit_success(b.root_pos, b.targets[:, 0], cfg.task.success_threshold)


def _lie_success(b: RawBatch, cfg: Config) -> np.ndarray:
    return rewards.lie_success(
        b.root_pos, b.body_pos[:, constants.HEAD_ID], b.targets[:, 0], b.targets[:, 1], LIE_SUCCESS
    )


def _carry_success(b: RawBatch, cfg: Config) -> np.ndarray:
    return rewards.carry_success(b.box_center(), b.targets[:, 0], cfg.task.success_threshold)


def fallen(b: RawBatch, cfg: Config) -> np.ndarray:
    """Returns bool [M]: a body other than feet and hands is below the termination height (after step 1)."""
    return step_kernel.fallen(b.body_pos, cfg.env.termination_height, b.elapsed)


def exploded(b: RawBatch) -> np.ndarray:
    """Returns bool [M]: a humanoid velocity beyond MAX_SPEED, a numerical blow-up that MuJoCo's own
    instability reset (at 1e10) did not catch; such an episode ends as a failure."""
    return step_kernel.exploded(b.qvel, MAX_SPEED)  # NaN counts as exploded


def box_low(b: RawBatch, cfg: Config) -> np.ndarray:
    """Returns bool [M]: the lowest box corner is within `cfg.env.box_termination_height` of the ground."""
    return np.min(b.corners()[:, :, 2], axis=1) < cfg.env.box_termination_height


def box_failure(b: RawBatch, cfg: Config, lifted_ever: np.ndarray) -> np.ndarray:
    """Returns bool [M]: the box is low (bottom < 0.3 m) away from its target after it had been lifted
    (dropped), or low and sliding faster than 1 m/s (kicked). A box resting on the floor before pick-up
    is not a failure; neither is putting it down within 0.5 m (horizontal) of the target."""
    center = b.box_center()
    far = np.linalg.norm((b.targets[:, 0] - center)[:, :2], axis=1) > rewards.CARRY_NEAR
    kicked = np.linalg.norm(b.obj_qvel[:, 0:2], axis=1) > BOX_KICK_SPEED
    return box_low(b, cfg) & far & (lifted_ever | kicked) & (b.elapsed > 1)


@dataclass(frozen=True)
class TaskSpec:
    """One task: its object pool kind, episode length, goal size and batched task functions."""

    name: str
    objects: str  # object family group: 'sit' | 'lie' | 'carry'
    episode_seconds: float
    goal_dim: int
    goal: Callable[[RawBatch, np.ndarray | None], np.ndarray]  # float32 [M, goal_dim] (into out if given)
    reward: Callable[[RawBatch, RawBatch, float, Config], np.ndarray]
    success: Callable[[RawBatch, Config], np.ndarray]
    free_object: bool = False
    vary_mass: bool = False  # carry_weights: fixed box size, mass uniform in cfg.task.box_mass_range
    num_targets: int = 1
    kind: int = step_kernel.SIT  # which goal / reward / success the vector env's compiled step computes

    @property
    def carries(self) -> bool:
        """Returns True for tasks with a free box (box-failure termination applies)."""
        return self.free_object


TASKS: dict[str, TaskSpec] = {
    "sit": TaskSpec("sit", "sit", 10.0, features.GOAL_DIMS["sit"], _sit_goal, _sit_reward, _sit_success),
    "lie": TaskSpec(
        "lie",
        "lie",
        10.0,
        features.GOAL_DIMS["lie"],
        _lie_goal,
        _lie_reward,
        _lie_success,
        num_targets=2,
        kind=step_kernel.LIE,
    ),
    "carry": TaskSpec(
        "carry",
        "carry",
        15.0,
        features.GOAL_DIMS["carry"],
        _carry_goal,
        _carry_reward,
        _carry_success,
        free_object=True,
        kind=step_kernel.CARRY,
    ),
    "carry_weights": TaskSpec(
        "carry_weights",
        "carry",
        15.0,
        features.GOAL_DIMS["carry_weights"],
        _carry_goal,
        _carry_reward,
        _carry_success,
        free_object=True,
        vary_mass=True,
        kind=step_kernel.CARRY,
    ),
}


def get_task(name: str) -> TaskSpec:
    """Returns the TaskSpec called `name`; raises ConfigError listing the valid names otherwise."""
    if name not in TASKS:
        raise ConfigError(f"task.name: unknown task {name!r}; valid tasks: {', '.join(TASKS)}")
    return TASKS[name]


def episode_steps(task: TaskSpec, cfg: Config) -> int:
    """Returns the episode length in control steps (cfg.task.episode_seconds, 0 = the task default)."""
    seconds = cfg.task.episode_seconds or task.episode_seconds
    return max(1, round(seconds * cfg.env.control_hz))

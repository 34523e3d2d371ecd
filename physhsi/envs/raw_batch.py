"""`RawBatch`: the simulator quantities of M environments in preallocated [M, ...] arrays.

The vector env gathers every env's row after each step in one compiled call (`batch_io.MjDataViews`), and
each `EnvCore` writes its episode constants when an episode starts or the object moves (`write_episode`).
Features, rewards and terminations are then computed for all M rows at once from these arrays (see
`physhsi.envs.tasks`). (`learner/batch.py` is the other batch: a PPO training batch of tensors.)
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from physhsi import features, kernels
from physhsi import geometry as geo
from physhsi.humanoid import constants


@dataclass
class RawBatch:
    """World-frame state of M envs (m, rad, s). Velocities of free joints are MuJoCo's (angular local)."""

    qpos: np.ndarray  # [M, 35] humanoid root pos, root quat, 28 DoF angles
    qvel: np.ndarray  # [M, 34] root lin vel (world), root ang vel (root frame), 28 DoF velocities
    body_pos: np.ndarray  # [M, 15, 3] body origins in BODY_NAMES order
    obj_pos: np.ndarray  # [M, 3] object frame origin
    obj_quat: np.ndarray  # [M, 4]
    obj_qvel: np.ndarray  # [M, 6] free object lin vel (world), ang vel (object frame); 0 when static
    targets: np.ndarray  # [M, 2, 3] task targets (sit: [sit, -]; lie: [hip, head]; carry: [box target, -])
    bbox_lo: np.ndarray  # [M, 3] object-frame bounding box at the episode's scale
    bbox_hi: np.ndarray  # [M, 3]
    elapsed: np.ndarray  # [M] int, control steps since the episode started

    @staticmethod
    def zeros(m: int) -> RawBatch:
        """Returns a batch of `m` all-zero rows (identity quaternions)."""
        b = RawBatch(
            qpos=np.zeros((m, constants.HUMANOID_NQ)),
            qvel=np.zeros((m, constants.HUMANOID_NV)),
            body_pos=np.zeros((m, constants.NUM_BODIES, 3)),
            obj_pos=np.zeros((m, 3)),
            obj_quat=geo.quat_identity((m,)),
            obj_qvel=np.zeros((m, 6)),
            targets=np.zeros((m, 2, 3)),
            bbox_lo=np.zeros((m, 3)),
            bbox_hi=np.zeros((m, 3)),
            elapsed=np.zeros(m, dtype=np.int64),
        )
        b.qpos[:, 3] = 1.0
        return b

    def copy(self) -> RawBatch:
        """Returns a deep copy (no shared memory)."""
        return copy.deepcopy(self)

    # Derived quantities, batched.
    @property
    def root_pos(self) -> np.ndarray:
        """Returns root positions [M, 3]."""
        return self.qpos[:, 0:3]

    @property
    def root_quat(self) -> np.ndarray:
        """Returns root orientations [M, 4] wxyz."""
        return self.qpos[:, 3:7]

    def obj_velocities_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the object's (linear [M,3] m/s, angular [M,3] rad/s) world velocities."""
        ang = np.empty((len(self.obj_quat), 3))
        kernels.rotate_rows(ang, self.obj_quat, self.obj_qvel[:, 3:6])
        return self.obj_qvel[:, 0:3], ang

    def corners(self) -> np.ndarray:
        """Returns the world corners [M, 8, 3] of the object's bounding box."""
        out = np.empty((len(self.obj_pos), 8, 3))
        kernels.box_corners(out, self.obj_pos, self.obj_quat, self.bbox_lo, self.bbox_hi)
        return out

    def box_center(self) -> np.ndarray:
        """Returns the world centre [M, 3] of the object's bounding box."""
        out = np.empty((len(self.obj_pos), 3))
        kernels.box_center(out, self.obj_pos, self.obj_quat, self.bbox_lo, self.bbox_hi)
        return out

    def state(self) -> np.ndarray:
        """Returns the 114-D state features float32 [M, 114] (physhsi.features)."""
        out = np.empty((len(self.qpos), features.STATE_DIM), np.float32)
        self.state_into(out)
        return out

    def state_into(self, out: np.ndarray) -> None:
        """Writes the 114-D state features of every row into out[:, :114] (out [M, >=114], float32)."""
        kernels.raw_state(out, self.qpos, self.qvel, self.body_pos, self.obj_pos, self.obj_quat)

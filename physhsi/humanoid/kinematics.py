"""Forward kinematics of the humanoid through MuJoCo, and finite-difference velocities for motion clips.

Clip velocities use central differences in the interior and one-sided differences at the two ends, so a
clip sampled at `fps` gives velocities at the same frames (units: m/s, rad/s, world frame for the root).
"""

from __future__ import annotations

import threading
from functools import lru_cache

import mujoco
import numpy as np

from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants, mjcf

_LOCK = threading.Lock()  # the cached MjData is shared; mj_kinematics calls must not interleave


@lru_cache(maxsize=1)
def _model_and_data() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><compiler angle='radian'/><worldbody>{mjcf.humanoid_body_xml()}</worldbody></mujoco>"
    )
    return model, mujoco.MjData(model)


def _check(name: str, arr: np.ndarray, width: int) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise DataError(f"forward_kinematics '{name}': expected shape [N, {width}], got {list(a.shape)}")
    return a


def forward_kinematics(
    root_pos: np.ndarray, root_quat: np.ndarray, dof_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Returns world (body_pos [N,15,3] m, body_quat [N,15,4] wxyz) of the 15 bodies in BODY_NAMES order.

    Inputs: root_pos [N,3] (m, world), root_quat [N,4] (wxyz, world), dof_pos [N,28] (rad, DoF order).
    """
    root_pos = _check("root_pos", root_pos, 3)
    root_quat = _check("root_quat", root_quat, 4)
    dof_pos = _check("dof_pos", dof_pos, constants.NUM_DOFS)
    n = root_pos.shape[0]
    if root_quat.shape[0] != n or dof_pos.shape[0] != n:
        raise DataError("forward_kinematics: root_pos, root_quat and dof_pos need the same N")
    qpos = np.concatenate([root_pos, geo.quat_normalize(root_quat), dof_pos], axis=1)
    body_pos = np.empty((n, constants.NUM_BODIES, 3))
    body_quat = np.empty((n, constants.NUM_BODIES, 4))
    model, data = _model_and_data()
    with _LOCK:
        for i in range(n):
            data.qpos[:] = qpos[i]
            mujoco.mj_kinematics(model, data)
            body_pos[i] = data.xpos[1:]
            body_quat[i] = data.xquat[1:]
    return body_pos, body_quat


def _fps_dt(fps: float, frames: int) -> float:
    if not np.isfinite(fps) or fps <= 0:
        raise DataError(f"clip 'fps': must be a positive number, got {fps}")
    if frames < 2:
        raise DataError(f"clip: needs at least 2 frames to difference, got {frames}")
    return 1.0 / float(fps)


def dof_velocities(dof_pos: np.ndarray, fps: float) -> np.ndarray:
    """Returns DoF velocities [T,28] (rad/s) of hinge angles dof_pos [T,28] sampled at `fps`."""
    dof_pos = np.asarray(dof_pos, dtype=np.float64)
    return np.gradient(dof_pos, _fps_dt(fps, dof_pos.shape[0]), axis=0)


def root_linear_velocity(root_pos: np.ndarray, fps: float) -> np.ndarray:
    """Returns root linear velocities [T,3] (m/s, world frame) of positions root_pos [T,3] at `fps`."""
    root_pos = np.asarray(root_pos, dtype=np.float64)
    return np.gradient(root_pos, _fps_dt(fps, root_pos.shape[0]), axis=0)


def root_angular_velocity(root_quat: np.ndarray, fps: float) -> np.ndarray:
    """Returns root angular velocities [T,3] (rad/s, world frame) of orientations root_quat [T,4] at `fps`."""
    q = geo.quat_normalize(np.asarray(root_quat, dtype=np.float64))
    dt = _fps_dt(fps, q.shape[0])
    # World-frame angular velocity: log(q_b ⊗ q_a*) / (time between a and b).
    ahead = np.concatenate([q[1:], q[-1:]], axis=0)
    behind = np.concatenate([q[:1], q[:-1]], axis=0)
    span = np.full(q.shape[0], 2.0 * dt)
    span[0] = span[-1] = dt
    return geo.quat_to_exp_map(geo.quat_mul(ahead, geo.quat_conj(behind))) / span[:, None]

"""Compiled batch I/O between the M envs' MuJoCo data and the vector env's arrays (numba).

`MjDataViews` keeps, per env, numpy views of the active `MjData`'s qpos / qvel / xpos / xquat / ctrl (they
point into MuJoCo's own memory, so a read through them is current after every `mj_step`). One compiled call
then copies every env's row into a `RawBatch` (`gather`), or writes every env's PD targets (`put_ctrl`):
per-env Python assignments cost ~4 us per env, a third of the overhead budget of a control step (issue 13).
A view is replaced whenever a reset switches an env to another model slot (`set`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numba.typed import List

from physhsi.envs.raw_batch import RawBatch
from physhsi.humanoid import constants
from physhsi.kernels import jit

ArrayList = Any  # a numba.typed.List of numpy views, one per env


@jit
def _gather(
    qpos_v: ArrayList,
    qvel_v: ArrayList,
    xpos_v: ArrayList,
    xquat_v: ArrayList,
    obj_body: np.ndarray,
    obj_dof: np.ndarray,
    idx: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    body_pos: np.ndarray,
    obj_pos: np.ndarray,
    obj_quat: np.ndarray,
    obj_qvel: np.ndarray,
    nonfinite: np.ndarray,
) -> None:
    nq, nv, nb = qpos.shape[1], qvel.shape[1], body_pos.shape[1]
    for n in range(idx.shape[0]):
        i = idx[n]
        q, v, x, xq = qpos_v[i], qvel_v[i], xpos_v[i], xquat_v[i]
        bad = False
        for k in range(q.shape[0]):  # every qpos, the object's and the projectiles' too
            if not np.isfinite(q[k]):
                bad = True
        nonfinite[i] = bad
        for k in range(nq):
            qpos[i, k] = q[k]
        for k in range(nv):
            qvel[i, k] = v[k]
        for b in range(nb):
            for d in range(3):
                body_pos[i, b, d] = x[1 + b, d]
        ob = obj_body[i]
        for d in range(3):
            obj_pos[i, d] = x[ob, d]
        for d in range(4):
            obj_quat[i, d] = xq[ob, d]
        dof = obj_dof[i]
        for d in range(6):
            obj_qvel[i, d] = v[dof + d] if dof >= 0 else 0.0


@jit
def _put_ctrl(ctrl_v: ArrayList, actions: np.ndarray, offset: np.ndarray, scale: np.ndarray) -> int:
    """Writes offset + scale * clip(actions [M, 28], -1, 1) into every env's ctrl; returns -1, or the first
    env index with a non-finite action (then nothing is written)."""
    for i in range(actions.shape[0]):
        for k in range(actions.shape[1]):
            if not np.isfinite(actions[i, k]):
                return i  # nothing written: the caller raises
    for i in range(actions.shape[0]):
        c = ctrl_v[i]
        for k in range(actions.shape[1]):
            a = min(max(float(actions[i, k]), -1.0), 1.0)
            c[k] = offset[k] + scale[k] * a
    return -1


class MjDataViews:
    """Views into M envs' active MjData arrays, for compiled gathers and control writes."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs
        self._qpos, self._qvel, self._xpos, self._xquat, self._ctrl = (List() for _ in range(5))
        self.obj_body = np.zeros(num_envs, np.int64)
        self.obj_dof = np.full(num_envs, -1, np.int64)
        self.nonfinite = np.zeros(num_envs, bool)  # set by `gather`: a non-finite qpos entry
        self._all = np.arange(num_envs, dtype=np.int64)
        self._offset = np.asarray(constants.ACTION_OFFSET, np.float64)
        self._scale = np.asarray(constants.ACTION_SCALE, np.float64)

    def set(self, i: int, data: mujoco.MjData, object_body: int, object_dof: int) -> None:
        """Points env `i` at `data` (its active slot); object_dof = -1 for a static object."""
        arrays = (data.qpos, data.qvel, data.xpos, data.xquat, data.ctrl)
        for lst, arr in zip(
            (self._qpos, self._qvel, self._xpos, self._xquat, self._ctrl), arrays, strict=True
        ):
            if len(lst) <= i:
                lst.append(arr)
            else:
                lst[i] = arr
        self.obj_body[i], self.obj_dof[i] = object_body, object_dof

    def gather(self, raw: RawBatch, idx: np.ndarray | None = None) -> None:
        """Copies the current state of envs `idx` (default all) into their rows of `raw` (every per-step
        field; episode constants and `elapsed` are the vector env's) and flags non-finite qpos."""
        rows = self._all if idx is None else np.asarray(idx, np.int64)
        _gather(
            self._qpos,
            self._qvel,
            self._xpos,
            self._xquat,
            self.obj_body,
            self.obj_dof,
            rows,
            raw.qpos,
            raw.qvel,
            raw.body_pos,
            raw.obj_pos,
            raw.obj_quat,
            raw.obj_qvel,
            self.nonfinite,
        )

    def put_ctrl(self, actions: np.ndarray) -> None:
        """Writes PD targets offset + scale * clip(actions, -1, 1) (rad) of actions [M, 28] into every env's
        ctrl; raises ValueError naming the env indices with a NaN or Inf action (then nothing is written)."""
        a = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
        if a.shape != (self.num_envs, constants.NUM_DOFS):
            raise ValueError(
                f"action: expected shape [{self.num_envs}, {constants.NUM_DOFS}], got {list(a.shape)}"
            )
        if a.dtype != np.float32 and a.dtype != np.float64:
            a = a.astype(np.float64)
        if _put_ctrl(self._ctrl, a, self._offset, self._scale) >= 0:
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"action: contains NaN or Inf (env indices {bad})")


@jit
def finish_step(
    state: np.ndarray,
    reward: np.ndarray,
    success: np.ndarray,
    terminated: np.ndarray,
    elapsed: np.ndarray,
    max_steps: int,
    returns: np.ndarray,
    succeeded: np.ndarray,
    history: np.ndarray,
    amp_obs: np.ndarray,
    truncated: np.ndarray,
    ep_return: np.ndarray,
    ep_success: np.ndarray,
) -> bool:
    """Episode bookkeeping of one vector step, per env i: truncated[i] (time limit, not terminated),
    returns / succeeded accumulated, ep_return / ep_success set where the episode ended (else 0), the
    state history [M, H, 114] shifted by the new state [M, >=114] and copied flat into amp_obs [M, H*114].
    Returns True when some episode ended."""
    any_done = False
    n_hist, dim = history.shape[1], history.shape[2]
    for i in range(reward.shape[0]):
        truncated[i] = elapsed[i] >= max_steps and not terminated[i]
        returns[i] += reward[i]
        succeeded[i] = succeeded[i] or success[i]
        done = terminated[i] or truncated[i]
        any_done = any_done or done
        ep_return[i] = returns[i] if done else 0.0
        ep_success[i] = 1.0 if done and succeeded[i] else 0.0
        for h in range(n_hist - 1):
            history[i, h] = history[i, h + 1]
        for k in range(dim):
            history[i, n_hist - 1, k] = state[i, k]
        for h in range(n_hist):
            amp_obs[i, h * dim : (h + 1) * dim] = history[i, h]
    return any_done

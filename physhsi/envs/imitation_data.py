"""Behaviour-cloning data from the motion library: (observation, PD target) pairs of tracked mocap.

A warm start for small sample budgets (a departure from the paper, `ppo.bc_starts`; off by default).
The demos carry no actions, but a PD-controlled character that reproduces a clip must aim its joints at
the clip's next pose, so the next frame's joint angles are the action label (in normalized action units,
`(q_next - ACTION_OFFSET) / ACTION_SCALE`). Starting from reference states (re-seated on the env's own
object, placeholder objects ahead of a walk, exactly as RSI does), each env tracks its clip with those
labels plus Gaussian noise on the executed action (DART-style, so the recorded states include small
deviations that the labels pull back from) until the clip ends, `steps` pass, or the character falls.
The labels stay the clean clip poses. The result is a policy that walks and sits down like the clips
for about a second before it drifts: a gait PPO can stabilise, where a standing start must first find one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from physhsi.config import Config
from physhsi.envs.motion_hooks import reference_state, task_motion_library
from physhsi.errors import DataError
from physhsi.humanoid import constants

MAX_TRIES = 200  # reference starts tried per rollout before the dataset is called unusable


def pose_action(dof_pos: np.ndarray) -> np.ndarray:
    """Returns the normalized action [.., 28] whose PD targets are the joint angles `dof_pos` [.., 28] (rad),
    clipped to the action range [-1, 1]."""
    return np.clip((dof_pos - constants.ACTION_OFFSET) / constants.ACTION_SCALE, -1.0, 1.0).astype(np.float32)


def _labelled_start(venv: Any, i: int, library: Any, rng: np.random.Generator, cfg: Config) -> int:
    """Resets env `i` of `venv` to a reference state that was not rejected; returns its global frame."""
    core = venv.cores[i]
    for _ in range(MAX_TRIES):
        ref = reference_state(library, rng, cfg)
        core.sampler = lambda _rng, ref=ref: ref
        rejected = core.rejected_starts
        venv.reset_env(i, use_rsi=True)
        if core.rejected_starts == rejected:  # a rejected start became a default start: no labels
            return ref.frame
    raise DataError(
        f"motion.dataset {cfg.motion.dataset!r}: {MAX_TRIES} reference starts in a row penetrated "
        f"or floated on the {cfg.task.name} objects; nothing to clone (ppo.bc_starts)"
    )


def tracking_pairs(
    cfg: Config, starts: int, seed: int = 0, steps: int = 40, noise: float = 0.1, envs: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (observations float32 [N, Do], action labels float32 [N, 28]) from `starts` tracked
    reference starts of cfg's task; the executed action adds N(0, u^2), u ~ U(0, noise) per start."""
    from physhsi.envs import make_vec_env

    envs = max(1, min(envs, starts))
    library = task_motion_library(cfg)
    fr = library.frames()
    rng = np.random.default_rng(seed)
    venv = make_vec_env(cfg.task.name, cfg, envs, seed=seed, auto_reset=False)
    frame = np.zeros(envs, np.int64)  # global frame index each env is at
    end = np.zeros(envs, np.int64)  # one past its clip's last frame
    left = np.zeros(envs, np.int64)  # control steps left in the current rollout
    scale = np.zeros(envs)
    active = np.ones(envs, bool)
    obs_rows: list[np.ndarray] = []
    act_rows: list[np.ndarray] = []
    begun = 0

    def start(i: int) -> None:
        nonlocal begun
        g = _labelled_start(venv, i, library, rng, cfg)
        frame[i], end[i] = g, fr["last"][g] + 1
        left[i], scale[i] = steps, rng.uniform(0.0, noise)
        begun += 1

    for i in range(envs):
        start(i)
    obs = venv.obs.copy()
    while active.any():
        label = pose_action(fr["dof_pos"][np.minimum(frame + 1, end - 1)])
        out = venv.step(
            label + scale[:, None].astype(np.float32) * rng.standard_normal(label.shape, np.float32)
        )
        obs_rows.append(obs[active])
        act_rows.append(label[active])
        frame += 1
        left -= 1
        obs = out.obs.copy()
        for i in np.flatnonzero(active & (out.terminated | (left <= 0) | (frame + 1 >= end))).tolist():
            if begun < starts:
                start(i)
                obs[i] = venv.obs[i]
            else:
                active[i] = False
    return np.concatenate(obs_rows), np.concatenate(act_rows)

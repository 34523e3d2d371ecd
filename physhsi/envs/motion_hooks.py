"""Wiring between the motion library and training: per-task demo data, RSI sampler, observation sizes.

The learner asks `demo_sampler(cfg)` for discriminator demos and the actors ask `rsi_sampler(cfg)` for
reference-state initialization; both draw from the same task-specific MotionLibrary. With the built-in
dataset a task sees locomotion clips plus its own interaction clips (sit: sit clips; lie: lie clips;
carry: box clips), as the public code samples demos per skill. A user dataset (YAML or folder) is used
whole: give each task its own dataset.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from physhsi import features
from physhsi import geometry as geo
from physhsi.config import Config
from physhsi.envs.core import ReferenceState, ResetStateSampler
from physhsi.envs.tasks import get_task
from physhsi.envs.tracking import ReferenceTracks
from physhsi.errors import DataError

# Built-in clip names start with their skill: idle_*, walk_*, sit_*, lie_*, carry_*.
BUILTIN_TASK_SKILLS: dict[str, tuple[str, ...]] = {
    "sit": ("idle", "walk", "sit"),
    "lie": ("idle", "walk", "lie"),
    "carry": ("idle", "walk", "carry"),
    "carry_weights": ("idle", "walk", "carry"),
}


# The clip-object target whose surface point anchors a re-seated reference start, per task object group.
ANCHOR_TARGET: dict[str, str] = {"sit": "seat", "lie": "lie_hip"}


def clip_anchor(clip: Any, name: str, obj_pos: np.ndarray, obj_quat: np.ndarray) -> np.ndarray | None:
    """Returns the world position [3] (m) of the clip object's target `name` (a surface point) for the
    object pose (obj_pos [3], obj_quat [4]); None when the clip's object has no such target."""
    obj = clip.obj
    if obj is None or name not in obj.target_names:
        return None
    return np.asarray(obj_pos, float) + geo.quat_rotate(np.asarray(obj_quat, float), obj.target(name))


def observation_dims(cfg: Config) -> tuple[int, int]:
    """Returns (policy obs dim = 114 + goal dim, discriminator obs dim = amp_history * 114) of cfg's task."""
    task = get_task(cfg.task.name)
    return features.STATE_DIM + task.goal_dim, max(1, cfg.env.amp_history) * features.STATE_DIM


@lru_cache(maxsize=8)
def task_motion_library(cfg: Config):  # type: ignore[no-untyped-def]  # MotionLibrary (lazy import)
    """Returns the MotionLibrary for cfg's task and dataset (cached per config)."""
    from physhsi.motion.library import MotionLibrary, read_dataset
    from physhsi.motion.synth import ensure_builtin

    if cfg.motion.dataset == "builtin":
        clips = read_dataset(ensure_builtin(cfg.motion.cache_dir))
        skills = BUILTIN_TASK_SKILLS[get_task(cfg.task.name).name]
        clips = [(p, w) for p, w in clips if p.stem.split("_")[0] in skills]
    else:
        clips = read_dataset(cfg.motion.dataset)
    if not clips:
        raise DataError(f"motion.dataset {cfg.motion.dataset!r}: no clips for task {cfg.task.name!r}")
    distance = (cfg.env.min_object_distance, cfg.env.max_object_distance)
    return MotionLibrary(
        clips,
        cfg.env.control_hz,
        cfg.env.amp_history,
        distance,
        cfg.motion.locomotion_goal,
        cfg.motion.mirror,
    )


def demo_sampler(cfg: Config) -> Callable[[int, np.random.Generator], np.ndarray]:
    """Returns `sample(n, rng) -> [n, amp_history * 114]` float32 demo discriminator observations."""
    library = task_motion_library(cfg)
    return lambda n, rng: library.sample_demo_observations(n, rng)


def reference_state(library: Any, rng: np.random.Generator, cfg: Config) -> ReferenceState:
    """Returns one RSI reference state of cfg's task (`.frame`: its global frame index in `library`'s arrays).

    The object is placed as in the clip when the clip has one (e.g. a seated start on the chair), with
    the anchor that re-seats it on the env's own object; for locomotion frames the env places it (1-10 m,
    clear of the character) at the bearing of the library's placeholder object (ahead of a walk)."""
    s = library.sample_reference_states(1, rng)
    has = bool(s.has_object[0])
    anchor = None
    anchor_name = ANCHOR_TARGET.get(get_task(cfg.task.name).objects)
    if has and anchor_name is not None:
        anchor = clip_anchor(library.clip(int(s.clip[0])), anchor_name, s.obj_pos[0], s.obj_quat[0])
    state = ReferenceState(
        anchor=anchor,
        root_pos=s.root_pos[0],
        root_quat=s.root_quat[0],
        root_linvel=s.root_linvel[0],
        root_angvel=s.root_angvel[0],
        dof_pos=s.dof_pos[0],
        dof_vel=s.dof_vel[0],
        obj_pos=s.obj_pos[0] if has else None,
        obj_quat=s.obj_quat[0] if has else None,
        obj_bearing=None if has else _bearing(s.obj_pos[0] - s.root_pos[0]),
        frame=int(s.frame[0]),
    )
    return state


def reference_tracks(cfg: Config) -> ReferenceTracks | None:
    """Returns the library's per-frame features for the tracking term of reference-start episodes, or
    None when `task.tracking_weight` or `env.rsi_prob` is 0 (physhsi/envs/tracking.py)."""
    if cfg.task.tracking_weight <= 0 or cfg.env.rsi_prob <= 0:
        return None
    frames = task_motion_library(cfg).frames()
    return ReferenceTracks(frames["features"], frames["last"])


def _bearing(v: np.ndarray) -> float:
    """Returns the world yaw (rad) of the horizontal direction of `v` [3]."""
    return float(np.arctan2(v[1], v[0]))


def rsi_sampler(cfg: Config) -> ResetStateSampler | None:
    """Returns `sample(rng) -> ReferenceState` drawing clip states for RSI, or None when rsi_prob is 0.

    See `reference_state` for where the object goes.
    """
    if cfg.env.rsi_prob <= 0:
        return None
    library = task_motion_library(cfg)
    return lambda rng: reference_state(library, rng, cfg)

"""Helpers for the eval tests: a tiny, untrained learner checkpoint written by the real checkpoint code."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.checkpoint import save_checkpoint
from learner.learner import Learner
from physhsi.config import load_config
from physhsi.envs import observation_dims

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"
# Two held-out sit objects keep scene compilation short; everything else is configs/smoke.yaml.
TINY = ["scene.test_sit_instances=2", "scene.test_lie_instances=2"]


def make_checkpoint(path: Path, task: str) -> Path:
    """Writes a checkpoint of a freshly initialized smoke-sized Learner for `task`; returns its path."""
    cfg = load_config(SMOKE, [f"task.name={task}", *TINY])
    obs_dim, amp_dim = observation_dims(cfg)
    learner = Learner(cfg, obs_dim, amp_dim, lambda n, rng: np.zeros((n, amp_dim), np.float32))
    return save_checkpoint(learner, path)

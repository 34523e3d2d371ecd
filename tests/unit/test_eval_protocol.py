"""Pure parts of the evaluation: protocol settings, trial splitting, policy extraction from checkpoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from launch.cli.eval_cmd import _clean
from launch.parallel_eval import split_trials
from learner.checkpoint import save_checkpoint
from learner.learner import Learner
from physhsi.config import load_config
from physhsi.envs import observation_dims
from physhsi.errors import ConfigError, DataError
from physhsi.evaluation import runner
from physhsi.evaluation.policy_io import load_policy, policy_state_from_payload
from physhsi.models import InferencePolicy


@pytest.mark.parametrize(("trials", "workers"), [(10, 3), (4096, 2), (2, 5), (1, 1)])
def test_split_trials_partitions_the_range(trials: int, workers: int) -> None:
    chunks = split_trials(trials, workers)
    assert [t for c in chunks for t in c] == list(range(trials))
    assert len(chunks) == min(trials, workers) and all(chunks)
    sizes = [len(c) for c in chunks]
    assert max(sizes) - min(sizes) <= 1


def test_perturb_kinds_follow_the_paper() -> None:
    assert runner.perturb_config("none").num_projectiles == 0
    p = runner.perturb_config("projectiles")
    assert (p.num_projectiles, p.projectile_mass, p.move_object_prob) == (20, 1.2, 0.0)
    assert runner.perturb_config("object_moved").move_object_prob == 1.0
    with pytest.raises(ConfigError, match="perturb"):
        runner.perturb_config("earthquake")


def test_eval_config_disables_rsi_and_sets_the_time_limit() -> None:
    cfg = runner.eval_config(load_config(None, ["env.rsi_prob=0.9"]), "lie")
    assert cfg.env.rsi_prob == 0.0 and cfg.task.episode_seconds == 20.0 and cfg.task.name == "lie"
    assert runner.eval_config(cfg, "sit", 2.0).task.episode_seconds == 2.0


def test_eval_spec_validates() -> None:
    with pytest.raises(ConfigError, match="dance"):
        runner.EvalSpec(task="dance")
    with pytest.raises(ConfigError, match="trials"):
        runner.EvalSpec(task="sit", trials=0)
    assert runner.trial_seed(0, 1) != runner.trial_seed(0, 2) != runner.trial_seed(1, 2)


def test_clean_turns_nan_into_null() -> None:
    assert _clean({"a": float("nan"), "b": [1.0, float("nan")], "c": "x"}) == {
        "a": None,
        "b": [1.0, None],
        "c": "x",
    }


@pytest.fixture
def learner_ckpt(tmp_path: Path) -> tuple[Learner, Path]:
    cfg = load_config("configs/smoke.yaml", ["task.name=carry", "learner.seed=3"])
    obs, amp = observation_dims(cfg)
    learner = Learner(cfg, obs, amp, lambda n, rng: np.zeros((n, amp), np.float32))
    learner.version = 17
    return learner, save_checkpoint(learner, tmp_path / "ckpt_00000017.pt")


def test_policy_from_checkpoint_equals_the_learners(learner_ckpt: tuple[Learner, Path]) -> None:
    learner, path = learner_ckpt
    loaded = load_policy(path)
    want = learner.policy_state()
    assert loaded.state.version == 17 and loaded.cfg.task.name == "carry"
    assert sorted(loaded.state.arrays) == sorted(want.arrays)
    for key, value in want.arrays.items():
        np.testing.assert_array_equal(loaded.state.arrays[key], value)
    obs = (
        np.random.default_rng(0).normal(size=(5, InferencePolicy.from_state(want).obs_dim)).astype(np.float32)
    )
    a, _ = InferencePolicy.from_state(loaded.state).act(obs, deterministic=True)
    b, _ = InferencePolicy.from_state(want).act(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)


def test_policy_extraction_errors_name_the_field(learner_ckpt: tuple[Learner, Path], tmp_path: Path) -> None:
    _, path = learner_ckpt
    payload = torch.load(path, weights_only=True)
    with pytest.raises(DataError, match=r"x\.pt: checkpoint field 'learner\.nets' is missing"):
        policy_state_from_payload({"learner": {}}, "x.pt")
    nets = dict(payload["learner"]["nets"])
    nets["policy.net.0.weight"] = nets["policy.net.0.weight"][:, :-1]  # obs size no longer fits the norm
    with pytest.raises(DataError, match=r"learner\.nets"):
        policy_state_from_payload({"learner": {**payload["learner"], "nets": nets}}, "x.pt")
    with pytest.raises(DataError, match="not found"):
        load_policy(tmp_path / "absent.pt")


def test_eval_config_restores_the_paper_protocol_after_a_training_curriculum() -> None:
    trained = load_config(
        None, ["env.max_object_distance=4.0", "scene.object_scale=[1.0, 1.0]", "scene.box_scale=[1.0, 1.0]"]
    )
    cfg = runner.eval_config(trained, "carry")
    assert (cfg.env.min_object_distance, cfg.env.max_object_distance) == (1.0, 10.0)
    assert cfg.scene.object_scale == (0.8, 1.2) and cfg.scene.box_scale == (0.5, 1.5)
    assert cfg.scene.box_size == (0.50, 0.35, 0.30)

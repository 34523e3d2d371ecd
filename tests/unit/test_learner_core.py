"""Learner ingest/update/version contract, exact checkpoint resume, and bad-input errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from learner.checkpoint import load_learner, save_checkpoint
from learner.learner import Learner
from physhsi.errors import DataError
from physhsi.fragment import Fragment
from physhsi.run.checkpoint_file import checkpoint_path, list_checkpoints, prune_checkpoints, read_checkpoint
from tests.support.learner_core import (
    ACT,
    AMP,
    OBS,
    demo_sampler,
    make_fragment,
    new_learner,
    tiny_config,
    train,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_update_contract_and_metrics() -> None:
    learner = new_learner()
    assert not learner.ready()
    learner.ingest(make_fragment(learner, seq=0, seed=0))
    assert not learner.ready() and learner.pending_samples == 32
    learner.ingest(make_fragment(learner, seq=1, seed=1))
    assert learner.ready()
    before = learner.policy_state()
    metrics = learner.update()
    after = learner.policy_state()
    assert (before.version, after.version, metrics["version"]) == (0, 1, 1.0)
    assert not np.array_equal(before.arrays["net.0.weight"], after.arrays["net.0.weight"])
    for key in (
        "policy_loss",
        "value_loss",
        "bounds_loss",
        "disc_loss",
        "disc_grad_penalty",
        "disc_demo_acc",
        "disc_agent_acc",
        "disc_demo_logit",
        "disc_agent_logit",
        "task_reward",
        "style_reward",
        "reward",
        "samples_trained",
        "episode_return",
    ):
        assert math.isfinite(metrics[key]), key
    assert metrics["samples_trained"] == 64 and metrics["episode_return"] == 2.0
    assert metrics["reward"] == pytest.approx(0.5 * metrics["task_reward"] + 0.5 * metrics["style_reward"])
    assert len(learner.replay) == 64 and not learner.ready()


def test_the_core_trains_what_it_is_given_and_refuses_a_future_version() -> None:
    """Admission (dedupe, staleness, value bounds) is the service's; the core counts and asserts only."""
    learner = new_learner()
    train(learner, 3)  # version 3, seqs 0..5 used
    assert learner.ingest(make_fragment(learner, seq=6, seed=5, version=0))  # lag 3: the service's call
    assert learner.ingest(make_fragment(learner, seq=6, seed=5))  # a repeated seq: the service dedupes
    with pytest.raises(DataError, match=r"'policy_version': 9 is ahead of the learner's version 3"):
        learner.ingest(make_fragment(learner, seq=8, seed=7, version=9))  # never passes admission
    assert learner.pending_samples == 64
    assert learner.counters["samples_received"] == 6 * 32 + 2 * 32
    assert learner.counters["fragments_received"] == 8
    assert not any(key.startswith("dropped_") for key in learner.counters)


def test_bad_fragment_and_bad_demo_sampler_raise_data_error() -> None:
    learner = new_learner()
    frag = make_fragment(learner, seq=0, seed=0)
    bad = Fragment(**{**frag.__dict__, "amp_obs": frag.amp_obs[..., :2]})
    with pytest.raises(DataError, match="amp_obs"):
        learner.ingest(bad)
    broken = Learner(tiny_config(), OBS, AMP, lambda n, rng: np.zeros((n, AMP + 1)), action_dim=ACT)
    broken.ingest(make_fragment(broken, seq=0, seed=0))
    with pytest.raises(DataError, match="demo sampler"):
        broken.update()


def constant_demos(n: int, rng: np.random.Generator) -> np.ndarray:
    """Every row the same: a redrawn demo pool equals the saved one, so resume can be compared bitwise."""
    return np.tile(np.linspace(0.5, 1.5, AMP, dtype=np.float32), (n, 1))


def test_resume_from_checkpoint_is_exact(tmp_path: Path) -> None:
    torch.manual_seed(123)
    reference = Learner(tiny_config(), OBS, AMP, constant_demos, action_dim=ACT)
    train(reference, 3)
    path = save_checkpoint(reference, checkpoint_path(tmp_path, 3))
    expected = train(reference, 2, seq0=100)

    resumed = load_learner(path, constant_demos)
    assert resumed.version == 3 and resumed.counters == read_checkpoint(path)["learner"]["counters"]
    got = train(resumed, 2, seq0=100)
    assert got == expected  # every metric, bitwise
    for (name, a), b in zip(
        reference.nets.state_dict().items(), resumed.nets.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), name
    assert torch.equal(reference.replay.data, resumed.replay.data)
    assert resumed.cfg == reference.cfg


def test_checkpoint_leaves_out_the_demo_pool_and_resume_redraws_it(tmp_path: Path) -> None:
    learner = new_learner(tiny_config())
    train(learner, 1)
    assert len(learner.demos) == learner.cfg.amp.demo_buffer_size
    path = save_checkpoint(learner, checkpoint_path(tmp_path, 1))
    state = read_checkpoint(path)["learner"]
    assert "demos" not in state  # 200k rows (180 MB) at the default size; rebuilt from the sampler
    resumed = load_learner(path, demo_sampler)
    assert len(resumed.demos) == learner.cfg.amp.demo_buffer_size
    assert torch.isfinite(resumed.demos.data).all() and float(resumed.demos.data.std()) > 0
    assert resumed.rng.bit_generator.state == learner.rng.bit_generator.state  # the redraw used its own RNG
    train(resumed, 1, seq0=10)  # and training goes on
    state["demos"] = learner.demos.state_dict()  # a checkpoint written before this change still loads
    older = new_learner()
    older.load_state_dict(state)
    assert torch.equal(older.demos.data, learner.demos.data)


def test_truncated_or_foreign_checkpoint_raises_data_error(tmp_path: Path) -> None:
    learner = new_learner()
    train(learner, 1)
    path = save_checkpoint(learner, tmp_path / "ckpt.pt")
    assert not list(tmp_path.glob(".*tmp*"))  # the temp file was renamed away
    data = path.read_bytes()
    torn = tmp_path / "torn.pt"
    torn.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"torn\.pt") as torn_err:
        load_learner(torn, demo_sampler)
    assert "\n" not in str(torn_err.value)
    pickled = tmp_path / "pickled.pt"
    torch.save({"obj": Path("x")}, pickled)  # a weights-only load refuses this, with paragraphs of advice
    with pytest.raises(DataError, match=r"pickled\.pt: corrupt") as pickled_err:
        read_checkpoint(pickled)
    assert "\n" not in str(pickled_err.value) and "weights_only" not in str(pickled_err.value)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(DataError, match=r"foreign\.pt.*format"):
        read_checkpoint(foreign)
    with pytest.raises(DataError, match="not found"):
        read_checkpoint(tmp_path / "missing.pt")
    other = Learner(tiny_config(), OBS + 1, AMP, demo_sampler, action_dim=ACT)
    with pytest.raises(DataError, match="dims"):
        other.load_state_dict(read_checkpoint(path)["learner"])


def test_prune_keeps_newest(tmp_path: Path) -> None:
    learner = new_learner()
    for update in (1, 2, 10):
        save_checkpoint(learner, checkpoint_path(tmp_path, update))
    assert [p.name for p in prune_checkpoints(tmp_path, keep=2)] == ["ckpt_00000001.pt"]
    assert [p.name for p in list_checkpoints(tmp_path)] == ["ckpt_00000002.pt", "ckpt_00000010.pt"]


def test_checkpoint_never_stores_the_shared_token(tmp_path: Path) -> None:
    import dataclasses

    import torch

    from learner.checkpoint import save_checkpoint

    base = tiny_config()
    service = dataclasses.replace(base.service, token="s3cret", redis_url="redis://:pw-s3cret@r:6379/0")
    path = save_checkpoint(new_learner(dataclasses.replace(base, service=service)), tmp_path / "c.pt")
    payload = torch.load(path, weights_only=True)
    assert "s3cret" not in payload["config_yaml"] and "redis://:REDACTED@r:6379/0" in payload["config_yaml"]
    assert b"s3cret" not in path.read_bytes()


def test_update_reports_episode_length_fall_rate_and_explained_variance() -> None:
    learner = new_learner()
    stats = [(np.array([10, 20], np.int32), np.array([1.0, 0.0], np.float32)),
             (np.array([30, 40], np.int32), np.array([0.0, 0.0], np.float32))]  # fmt: skip
    for seq, (lengths, falls) in enumerate(stats):
        frag = make_fragment(learner, seq=seq, seed=seq)
        learner.ingest(Fragment(**{**vars(frag), "episode_lengths": lengths, "episode_falls": falls}))
    metrics = learner.update()
    assert metrics["episode_length"] == 25.0 and metrics["fall_rate"] == 0.25
    assert metrics["episode_length_s"] == pytest.approx(25.0 / learner.cfg.env.control_hz)
    assert math.isfinite(metrics["explained_variance"]) and metrics["explained_variance"] <= 1.0
    later = train(learner, 1, seq0=2)[0]  # fragments of an older actor (no lengths/falls)
    assert "fall_rate" not in later and "episode_length" not in later and "explained_variance" in later


def test_value_bounds_are_the_services_rule_not_the_cores() -> None:
    cfg = tiny_config()
    learner = new_learner(cfg)
    frag = make_fragment(learner, seq=0, seed=0)
    frag.obs[0, 0, 0] = 2e4  # finite, over the default service.max_abs_obs=1e4 (the service rejects it)
    assert learner.ingest(frag)  # the core does not re-judge what the service admitted
    frag.obs[0, 0, 0] = np.nan
    with pytest.raises(DataError, match=r"'obs'.*NaN"):  # but asserts what training needs
        learner.ingest(frag)
    assert learner.counters["fragments_received"] == 1


def test_resume_falls_back_past_a_torn_newest_checkpoint(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    import os

    from learner.checkpoint import load_newest_learner
    from physhsi.run.checkpoint_file import remove_orphan_temps

    learner = new_learner()
    train(learner, 1)
    good = save_checkpoint(learner, checkpoint_path(tmp_path, 1))
    train(learner, 1, seq0=10)
    newest = save_checkpoint(learner, checkpoint_path(tmp_path, 2))
    newest.write_bytes(newest.read_bytes()[:1000])  # a crash / full disk mid-write, outside `_write`
    with caplog.at_level("WARNING"):
        loaded = load_newest_learner(tmp_path, demo_sampler)
    assert loaded is not None and loaded[1] == good and loaded[0].version == 1
    warning = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warning) == 1 and "\n" not in warning[0]
    assert "ckpt_00000002.pt" in warning[0] and "resuming from ckpt_00000001.pt" in warning[0]
    assert list_checkpoints(tmp_path) == [good]  # the torn one is set aside (.corrupt), not retried
    assert (tmp_path / "checkpoints" / "ckpt_00000002.pt.corrupt").exists()
    good.write_bytes(b"junk")
    with pytest.raises(DataError, match="no readable checkpoint"):
        load_newest_learner(tmp_path, demo_sampler)
    folder = tmp_path / "checkpoints"
    dead = folder / ".ckpt_00000003.pt.tmp-999999999"  # no such pid: its writer died mid-write
    live = folder / f".ckpt_00000004.pt.tmp-{os.getppid()}"  # a running writer's file is left alone
    dead.write_bytes(b"x")
    live.write_bytes(b"x")
    assert remove_orphan_temps(tmp_path) == [dead]
    assert not dead.exists() and live.exists()

"""Status document additions (schema 2): the episodes window, the eval field and the history ring buffer."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from learner.service.control import ControlState
from learner.service.status.document import STATUS_SCHEMA_VERSION, build_status
from learner.service.status.http import dashboard_html, status_metrics
from learner.service.status.tracker import StatusTracker
from learner.service.status.trends import EPISODE_WINDOW, EpisodeWindow, HistoryRing
from physhsi.errors import DataError


class Clock:
    """A settable clock (seconds)."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def _status(tracker: StatusTracker, version: int = 3) -> dict[str, Any]:
    return build_status(
        tracker, ControlState(1), weight_version=version, queue_depth=0, queue_capacity=4, stale_after=10.0
    )


def _paths(doc: Any, prefix: str = "") -> set[str]:
    if not isinstance(doc, dict):
        return {prefix}
    return set().union(*(_paths(v, f"{prefix}.{k}" if prefix else k) for k, v in doc.items()))


def _lookup(doc: dict[str, Any], path: str) -> Any:
    for key in path.split("."):
        doc = doc[key]
    return doc


def test_episode_window_keeps_the_newest_episodes(rng: np.random.Generator) -> None:
    window = EpisodeWindow()
    assert window.section() == {"finished": 0, "window": 0, "return_mean": None, "success_rate": None}
    chunks = [(rng.random(n) * 10, (rng.random(n) < 0.3).astype(np.float32)) for n in (150, 0, 90, 7)]
    for returns, successes in chunks:
        window.add(returns, successes)
    all_r = np.concatenate([c[0] for c in chunks])
    all_s = np.concatenate([c[1] for c in chunks])
    sec = window.section()
    assert sec["finished"] == 247 and sec["window"] == EPISODE_WINDOW
    assert sec["return_mean"] == pytest.approx(all_r[-EPISODE_WINDOW:].mean())
    assert sec["success_rate"] == pytest.approx(all_s[-EPISODE_WINDOW:].mean())
    window.add(np.arange(500.0), np.ones(500))  # a batch bigger than the window replaces it entirely
    assert window.section()["return_mean"] == pytest.approx(np.arange(300.0, 500.0).mean())
    assert window.section()["success_rate"] == 1.0 and window.section()["finished"] == 747


def test_accepted_fragments_feed_the_episodes_section() -> None:
    tracker = StatusTracker(Clock())
    tracker.accepted("a0", 16, 0, 0.5, np.array([1.0, 3.0], np.float32), np.array([0.0, 1.0], np.float32))
    tracker.accepted("a0", 16, 0, 0.5)  # a fragment that finished no episode (and an older caller)
    tracker.accepted("a1", 16, 0, 0.5, np.array([8.0], np.float32), np.array([1.0], np.float32))
    doc = _status(tracker)
    assert doc["schema_version"] == STATUS_SCHEMA_VERSION == 2
    assert doc["episodes"] == {"finished": 3, "window": 3, "return_mean": 4.0, "success_rate": 2 / 3,
                               "episode_length": None, "episode_length_s": None, "fall_rate": None}  # fmt: skip


def test_eval_field_is_null_until_reported_then_latest_wins() -> None:
    clock = Clock()
    tracker = StatusTracker(clock)
    assert _status(tracker)["eval"] == {"success_rate": None, "trials": None, "time": None}
    tracker.eval_result(0.4, 50)
    clock.now += 7.0
    tracker.eval_result(0.75, 20)
    assert _status(tracker)["eval"] == {"success_rate": 0.75, "trials": 20, "time": 1007.0}
    for rate, trials, field in ((1.5, 10, "success_rate"), (float("nan"), 10, "success_rate"),
                                (0.5, 0, "trials"), (0.5, 2.5, "trials"), (0.5, True, "trials")):  # fmt: skip
        with pytest.raises(DataError, match=f"'{field}'"):
            tracker.eval_result(rate, trials)  # type: ignore[arg-type]
    assert _status(tracker)["eval"]["success_rate"] == 0.75  # a bad report changes nothing


def test_history_ring_is_bounded_and_oldest_first() -> None:
    ring = HistoryRing(size=3)
    assert ring.due(0.0, 1.0) and ring.points() == []
    for i in range(5):
        ring.add({"i": i}, float(i))
    assert ring.points() == [{"i": 2}, {"i": 3}, {"i": 4}]
    assert not ring.due(4.5, 1.0) and ring.due(5.0, 1.0)


def test_updates_record_at_most_one_point_per_second() -> None:
    clock, version = Clock(), [0]
    tracker = StatusTracker(clock, weight_version=lambda: version[0], history_size=3)
    for step in range(12):  # an update every 0.4 s, at t = 0, 0.4, ..., 4.4
        tracker.accepted("a0", 100, version[0], 0.1 * step)
        version[0] += 1
        tracker.updated({"task_reward": 0.1 * step, "disc_agent_acc": 0.5, "batch_samples": 100.0}, 100)
        clock.now += 0.4
    points = tracker.history()
    # points at t = 0, 1.2, 2.4, 3.6 (updates 1, 4, 7, 10); the ring keeps the newest 3
    assert [round(p["time"] - 1000.0, 6) for p in points] == [1.2, 2.4, 3.6]
    assert [p["updates"] for p in points] == [4, 7, 10]
    assert [p["weight_version"] for p in points] == [4, 7, 10]  # the version published by that update
    assert [p["samples"]["trained"] for p in points] == [400, 700, 1000]
    assert [p["rewards"]["task_mean"] for p in points] == pytest.approx([0.3, 0.6, 0.9])
    clock.now = 1000.0 + 3.6 + 0.5
    assert not tracker.record_history(min_interval_s=1.0)  # the newest point is 0.5 s old
    assert tracker.record_history(min_interval_s=0.0) and len(tracker.history()) == 3


def test_history_point_is_a_subset_of_the_status_document() -> None:
    clock = Clock()
    tracker = StatusTracker(clock, weight_version=lambda: 3)
    tracker.accepted("a0", 64, 2, 0.2, np.array([2.0]), np.array([1.0]))
    clock.now += 2.0
    tracker.updated({"task_reward": 0.2, "style_reward": 0.6, "disc_agent_acc": 0.7, "disc_demo_acc": 0.9,
                     "batch_samples": 64.0}, 64)  # fmt: skip
    tracker.eval_result(0.5, 10)
    point, doc = tracker.history()[-1], _status(tracker)
    expected = {"time", "weight_version", "updates", "samples.received", "samples.trained",
                "samples.per_second_10s", "rewards.task_mean", "rewards.style_mean",
                "discriminator.demo_accuracy", "discriminator.agent_accuracy", "discriminator.demo_logit",
                "discriminator.agent_logit", "episodes.success_rate", "episodes.episode_length",
                "episodes.episode_length_s", "episodes.fall_rate", "ppo.approx_kl", "ppo.clip_fraction",
                "ppo.explained_variance", "ppo.learning_rate", "ppo.action_std", "eval.success_rate"}  # fmt: skip
    assert _paths(point) == expected and _paths(point) - {"time"} <= _paths(doc)
    for path in expected - {"time"}:
        assert _lookup(point, path) == _lookup(doc, path), path  # same clock, nothing happened between
    assert point["eval"]["success_rate"] == 0.5 and point["episodes"]["success_rate"] == 1.0


def test_metrics_expose_episodes_and_eval() -> None:
    tracker = StatusTracker(Clock())
    tracker.accepted("a0", 8, 0, 0.0, np.array([1.0, 2.0]), np.array([1.0, 0.0]))
    names = {fam.name: fam for fam in status_metrics(_status(tracker))}
    assert names["physhsi_episode_success_rate"].samples[0].value == 0.5
    assert names["physhsi_episodes_finished"].samples[0].value == 2
    assert np.isnan(names["physhsi_eval_success_rate"].samples[0].value)  # not reported yet


def test_dashboard_reads_fields_the_status_document_has() -> None:
    page = dashboard_html().decode()
    tracker = StatusTracker(Clock())
    doc = _status(tracker)
    for path in ("samples.received", "rewards.task_mean", "rewards.style_mean", "discriminator.demo_accuracy",
                 "discriminator.agent_accuracy", "samples.per_second_10s", "episodes.success_rate",
                 "eval.success_rate", *NEW_STATUS_PATHS):  # fmt: skip
        assert f'"{path}"' in page and path in _paths(doc), path
    actor_fields = ("id", "host", "envs", "incarnation", "samples_per_second", "policy_lag", "rejects",
                    "restarts", "last_seen_age_s", "stale")  # fmt: skip
    for key in actor_fields:
        assert f"a.{key}" in page, key
    control = ControlState(1)
    control.register("a0", "h", 2, "i0")
    row = build_status(tracker, control, weight_version=0, queue_depth=0, queue_capacity=1,
                       stale_after=10.0)["actors"][0]  # fmt: skip
    assert set(actor_fields) <= set(row)


# Status fields carrying the learner's training diagnostics, and the `Learner.update` key behind each.
NEW_STATUS_PATHS = {
    "episodes.episode_length": "episode_length",
    "episodes.episode_length_s": "episode_length_s",
    "episodes.fall_rate": "fall_rate",
    "discriminator.demo_logit": "disc_demo_logit",
    "discriminator.agent_logit": "disc_agent_logit",
    "ppo.approx_kl": "approx_kl",
    "ppo.clip_fraction": "clip_fraction",
    "ppo.explained_variance": "explained_variance",
    "ppo.learning_rate": "learning_rate",
    "ppo.action_std": "action_std",
}


def test_status_carries_the_training_diagnostics_of_the_last_update() -> None:
    tracker = StatusTracker(Clock())
    doc = _status(tracker)
    assert all(_lookup(doc, path) is None for path in NEW_STATUS_PATHS)  # before any update: null
    metrics = {key: 0.125 * (i + 1) for i, key in enumerate(NEW_STATUS_PATHS.values())}
    tracker.updated({**metrics, "disc_demo_acc": 0.8, "disc_agent_acc": 0.6, "batch_samples": 64.0}, 64)
    doc = _status(tracker)
    for path, key in NEW_STATUS_PATHS.items():
        assert _lookup(doc, path) == metrics[key], path
    assert doc["last_update"]["fall_rate"] == metrics["fall_rate"]
    point = tracker.history()[-1]
    for path in NEW_STATUS_PATHS:
        assert _lookup(point, path) == _lookup(doc, path), path


def test_status_of_a_learner_without_the_new_metrics_shows_null() -> None:
    tracker = StatusTracker(Clock())
    tracker.updated({"task_reward": 0.2, "approx_kl": 0.01, "batch_samples": 8.0}, 8)  # an older core
    doc = _status(tracker)
    assert doc["ppo"]["approx_kl"] == 0.01 and doc["ppo"]["learning_rate"] is None
    assert doc["episodes"]["fall_rate"] is None and doc["episodes"]["episode_length"] is None


def test_status_table_shows_the_diagnostics_and_tolerates_an_old_document() -> None:
    from launch.cli.status_cmd import format_status

    tracker = StatusTracker(Clock())
    tracker.updated({"approx_kl": 0.0125, "fall_rate": 0.25, "episode_length": 90.0, "episode_length_s": 3.0,
                     "disc_demo_logit": 1.5, "batch_samples": 8.0}, 8)  # fmt: skip
    doc = _status(tracker)
    text = format_status(doc)
    assert "approx_kl=0.0125" in text and "learning_rate=-" in text and "fall_rate 0.25" in text
    assert "length 90 steps (3 s)" in text and "disc logit demo 1.5 agent -" in text
    doc.pop("ppo")  # a schema-2 document from before these fields
    for key in ("episode_length", "episode_length_s", "fall_rate"):
        doc["episodes"].pop(key)
    old = format_status(doc)
    assert "approx_kl=-" in old and "fall_rate -" in old

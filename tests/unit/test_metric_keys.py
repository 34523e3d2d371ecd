"""One name per metric: the keys module, the learner's update dict, the docs, metrics.csv and the dashboard."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest

from learner.service.status.document import build_status
from learner.service.status.tracker import StatusTracker
from physhsi import metric_keys
from physhsi.run.metrics_log import MetricsLog, read_metrics
from tests.support.learner_core import make_fragment, new_learner

SCHEMA = Path(__file__).resolve().parents[2] / "docs" / "status-schema.md"


def _module_names() -> set[str]:
    """Returns every name the module defines: its string constants and the keys and paths of its tables."""
    names = {v for k, v in vars(metric_keys).items() if k.isupper() and isinstance(v, str)}
    names |= (
        set(metric_keys.UPDATE_KEYS) | set(metric_keys.CSV_COLUMNS) | set(metric_keys.UPDATE_ALIASES.values())
    )
    names |= (
        set(metric_keys.STATUS_PATHS)
        | set(metric_keys.STATUS_PATHS.values())
        | set(metric_keys.LEGACY_COLUMNS)
    )
    return names


def test_every_name_in_the_module_is_documented() -> None:
    documented = set(re.findall(r"`([^`\s]+)`", SCHEMA.read_text()))
    missing = sorted(_module_names() - documented)
    assert not missing, f"not in docs/status-schema.md: {missing}"


def test_keys_are_unique_and_tables_use_module_keys() -> None:
    assert len(set(metric_keys.UPDATE_KEYS)) == len(metric_keys.UPDATE_KEYS)
    assert len(set(metric_keys.CSV_COLUMNS)) == len(metric_keys.CSV_COLUMNS)
    assert set(metric_keys.FROM_UPDATE) <= set(metric_keys.UPDATE_KEYS)
    assert set(metric_keys.STATUS_PATHS) | {metric_keys.WALL_S, metric_keys.ACTORS_ALIVE} == set(
        metric_keys.CSV_COLUMNS
    )


@pytest.mark.usefixtures("one_torch_thread")
def test_learner_update_keys_are_all_in_the_module() -> None:
    learner = new_learner()
    for seq in range(2):
        learner.ingest(make_fragment(learner, seq=seq, seed=seq))
    metrics = learner.update()
    unknown = sorted(set(metrics) - set(metric_keys.UPDATE_KEYS))
    assert not unknown, f"Learner.update() keys missing from physhsi.metric_keys: {unknown}"
    no_episode_lengths = {
        metric_keys.EPISODE_LENGTH,
        metric_keys.EPISODE_LENGTH_S,
        metric_keys.FALL_RATE,
    }  # the toy fragments lack them
    assert set(metric_keys.FROM_UPDATE) - no_episode_lengths <= set(metrics)


def test_status_document_has_every_status_path() -> None:
    from learner.service.control import ControlState

    tracker = StatusTracker(clock=lambda: 100.0)
    tracker.updated({key: 0.5 for key in metric_keys.FROM_UPDATE}, 64)
    doc = build_status(
        tracker, ControlState(1), weight_version=3, queue_depth=0, queue_capacity=8, stale_after=10.0
    )
    for key, path in metric_keys.STATUS_PATHS.items():
        section = path.split(".")[0]
        assert section in doc, path
        if key in metric_keys.FROM_UPDATE:
            assert metric_keys.status_value(doc, path) == 0.5, path


def _dashboard() -> str:
    return resources.files("physhsi").joinpath("data/dashboard.html").read_text()


def test_dashboard_series_are_metric_keys_read_from_their_status_fields() -> None:
    page = _dashboard()
    picks = dict(re.findall(r"^\s*(\w+): num\(pick\(s, \"([\w.]+)\"\)\)", page, re.M))
    assert picks, "the dashboard's scalars() mapping was not found"
    assert picks.pop("x") == metric_keys.STATUS_PATHS[metric_keys.SAMPLES_RECEIVED]  # the charts' x axis
    for key, path in picks.items():
        assert metric_keys.STATUS_PATHS.get(key) == path, (key, path)
    series = {n for group in re.findall(r'data-series="([^"]+)"', page) for n in group.split(",")}
    assert series and series <= set(picks), sorted(series - set(picks))
    assert series <= set(metric_keys.CSV_COLUMNS)


def test_an_old_metrics_csv_is_read_and_resumed_under_the_new_keys(tmp_path: Path) -> None:
    (tmp_path / "metrics.csv").write_text("wall_s,disc_acc_demo,disc_acc_agent\n1,0.9,0.4\n")
    assert read_metrics(tmp_path)[metric_keys.DISC_DEMO_ACC] == [0.9]
    log = MetricsLog(tmp_path)
    assert log.columns == ("wall_s", "disc_acc_demo", "disc_acc_agent")  # the old header is kept
    log.append({metric_keys.WALL_S: 2.0, metric_keys.DISC_DEMO_ACC: 0.8, metric_keys.DISC_AGENT_ACC: 0.3})
    assert read_metrics(tmp_path)[metric_keys.DISC_AGENT_ACC] == [0.4, 0.3]
    assert log.last_row() == {
        metric_keys.WALL_S: 2.0,
        metric_keys.DISC_DEMO_ACC: 0.8,
        metric_keys.DISC_AGENT_ACC: 0.3,
    }

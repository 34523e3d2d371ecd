"""One name per metric: the keys module, the learner's update dict, the docs, metrics.csv and the dashboard."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest

from learner.service.status.document import build_status
from learner.service.status.tracker import StatusTracker
from physhsi import metric_keys as mk
from physhsi.run.metrics_log import MetricsLog, read_metrics
from tests.unit.test_learner_core import make_fragment, new_learner

SCHEMA = Path(__file__).resolve().parents[2] / "docs" / "status-schema.md"


def _module_names() -> set[str]:
    """Returns every name the module defines: its string constants and the keys and paths of its tables."""
    names = {v for k, v in vars(mk).items() if k.isupper() and isinstance(v, str)}
    names |= set(mk.UPDATE_KEYS) | set(mk.CSV_COLUMNS) | set(mk.UPDATE_ALIASES.values())
    names |= set(mk.STATUS_PATHS) | set(mk.STATUS_PATHS.values()) | set(mk.LEGACY_COLUMNS)
    return names


def test_every_name_in_the_module_is_documented() -> None:
    documented = set(re.findall(r"`([^`\s]+)`", SCHEMA.read_text()))
    missing = sorted(_module_names() - documented)
    assert not missing, f"not in docs/status-schema.md: {missing}"


def test_keys_are_unique_and_tables_use_module_keys() -> None:
    assert len(set(mk.UPDATE_KEYS)) == len(mk.UPDATE_KEYS)
    assert len(set(mk.CSV_COLUMNS)) == len(mk.CSV_COLUMNS)
    assert set(mk.FROM_UPDATE) <= set(mk.UPDATE_KEYS)
    assert set(mk.STATUS_PATHS) | {mk.WALL_S, mk.ACTORS_ALIVE} == set(mk.CSV_COLUMNS)


@pytest.mark.usefixtures("one_torch_thread")
def test_learner_update_keys_are_all_in_the_module() -> None:
    learner = new_learner()
    for seq in range(2):
        learner.ingest(make_fragment(learner, seq=seq, seed=seq))
    metrics = learner.update()
    unknown = sorted(set(metrics) - set(mk.UPDATE_KEYS))
    assert not unknown, f"Learner.update() keys missing from physhsi.metric_keys: {unknown}"
    no_episode_lengths = {mk.EPISODE_LENGTH, mk.EPISODE_LENGTH_S, mk.FALL_RATE}  # the toy fragments lack them
    assert set(mk.FROM_UPDATE) - no_episode_lengths <= set(metrics)


def test_status_document_has_every_status_path() -> None:
    from learner.service.control import ControlState

    tracker = StatusTracker(clock=lambda: 100.0)
    tracker.updated({key: 0.5 for key in mk.FROM_UPDATE}, 64)
    doc = build_status(
        tracker, ControlState(1), weight_version=3, queue_depth=0, queue_capacity=8, stale_after=10.0
    )
    for key, path in mk.STATUS_PATHS.items():
        section = path.split(".")[0]
        assert section in doc, path
        if key in mk.FROM_UPDATE:
            assert mk.status_value(doc, path) == 0.5, path


def _dashboard() -> str:
    return resources.files("physhsi").joinpath("data/dashboard.html").read_text()


def test_dashboard_series_are_metric_keys_read_from_their_status_fields() -> None:
    page = _dashboard()
    picks = dict(re.findall(r"^\s*(\w+): num\(pick\(s, \"([\w.]+)\"\)\)", page, re.M))
    assert picks, "the dashboard's scalars() mapping was not found"
    assert picks.pop("x") == mk.STATUS_PATHS[mk.SAMPLES_RECEIVED]  # the charts' x axis
    for key, path in picks.items():
        assert mk.STATUS_PATHS.get(key) == path, (key, path)
    series = {n for group in re.findall(r'data-series="([^"]+)"', page) for n in group.split(",")}
    assert series and series <= set(picks), sorted(series - set(picks))
    assert series <= set(mk.CSV_COLUMNS)


def test_an_old_metrics_csv_is_read_and_resumed_under_the_new_keys(tmp_path: Path) -> None:
    (tmp_path / "metrics.csv").write_text("wall_s,disc_acc_demo,disc_acc_agent\n1,0.9,0.4\n")
    assert read_metrics(tmp_path)[mk.DISC_DEMO_ACC] == [0.9]
    log = MetricsLog(tmp_path)
    assert log.columns == ("wall_s", "disc_acc_demo", "disc_acc_agent")  # the old header is kept
    log.append({mk.WALL_S: 2.0, mk.DISC_DEMO_ACC: 0.8, mk.DISC_AGENT_ACC: 0.3})
    assert read_metrics(tmp_path)[mk.DISC_AGENT_ACC] == [0.4, 0.3]
    assert log.last_row() == {mk.WALL_S: 2.0, mk.DISC_DEMO_ACC: 0.8, mk.DISC_AGENT_ACC: 0.3}

"""One name per metric: the keys module, the learner's update dict, the docs, metrics.csv and the dashboard."""

from __future__ import annotations

import ast
import inspect
import json
import math
import re
from importlib import resources
from pathlib import Path

import pytest

from learner.service.status.document import build_status
from learner.service.status.http import SERIES_MARK, dashboard_html, dashboard_series, status_metrics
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
    tracker.eval_result(0.5, 10)
    doc = build_status(
        tracker, ControlState(1), weight_version=3, queue_depth=0, queue_capacity=8, stale_after=10.0
    )
    for key, path in metric_keys.STATUS_PATHS.items():
        section = path.split(".")[0]
        assert section in doc, path
        if key in metric_keys.FROM_UPDATE:
            assert metric_keys.status_value(doc, path) == 0.5, path
    assert tuple(doc[metric_keys.FRAGMENTS_FIELD]) == metric_keys.FRAGMENT_OUTCOMES  # in this order
    documented = set(re.findall(r"`([^`\s]+)`", SCHEMA.read_text()))
    for name, path in vars(metric_keys).items():
        if name.endswith("_FIELD"):
            assert metric_keys.status_value(doc, path) is not None, path
    for outcome in metric_keys.FRAGMENT_OUTCOMES:
        assert f"{metric_keys.FRAGMENTS_FIELD}.{outcome}" in documented, outcome


def _dashboard() -> str:
    return resources.files("physhsi").joinpath("data/dashboard.html").read_text()


def _status_fields() -> set[str]:
    """Returns every status field the module names: each path and each of its dotted parts."""
    paths = set(metric_keys.STATUS_PATHS.values())
    paths |= {v for k, v in vars(metric_keys).items() if k.endswith("_FIELD") or k.startswith("ACTOR_")}
    return paths | {part for path in paths for part in path.split(".")}


def test_dashboard_series_come_from_the_module() -> None:
    page = _dashboard()  # the page as written: no status field of its own
    spelled = sorted(
        p for p in metric_keys.STATUS_PATHS.values() if re.search(rf"[\"'`]{re.escape(p)}[\"'`]", page)
    )
    assert not spelled and 'pick(s, "' not in page, f"status fields spelled in dashboard.html: {spelled}"
    assert page.count(SERIES_MARK.decode()) == 1
    assert dashboard_series() == {"x": metric_keys.SAMPLES_RECEIVED, "paths": metric_keys.STATUS_PATHS}
    served = dashboard_html().decode()
    assert json.dumps(dashboard_series()) in served and SERIES_MARK.decode() not in served
    # the charts and the summary line name their series by metric key
    series = {n for group in re.findall(r'data-series="([^"]+)"', page) for n in group.split(",")}
    used = set(re.findall(r"\bv\.(\w+)\b(?!\()", page))  # v.<key>, not a method call
    assert series and used and (series | used) <= set(metric_keys.STATUS_PATHS), sorted(
        (series | used) - set(metric_keys.STATUS_PATHS)
    )


def _exposed(name: str, kind: str) -> str:
    return f"{name}_total" if kind == metric_keys.COUNTER else name


# What GET /metrics exposes: users' scrapes and alerts depend on these names, so they stay.
PROMETHEUS_NAMES = (
    "physhsi_weight_version", "physhsi_samples_received_total", "physhsi_samples_accepted_total",
    "physhsi_samples_trained_total", "physhsi_samples_per_second", "physhsi_updates_total",
    "physhsi_fragments_total", "physhsi_queue_depth", "physhsi_loss", "physhsi_task_reward_mean",
    "physhsi_style_reward_mean", "physhsi_disc_agent_accuracy", "physhsi_episodes_finished_total",
    "physhsi_episode_return_mean", "physhsi_episode_success_rate", "physhsi_eval_success_rate",
    "physhsi_actors_registered", "physhsi_actor_samples_per_second", "physhsi_actor_policy_lag",
    "physhsi_actor_rejects", "physhsi_actor_restarts", "physhsi_actor_stale",
)  # fmt: skip


def test_prometheus_families_are_the_module_table() -> None:
    from learner.service.control import ControlState

    tracker = StatusTracker(clock=lambda: 100.0)
    tracker.updated({metric_keys.POLICY_LOSS: 0.25, metric_keys.TASK_REWARD: 0.5}, 64)
    control = ControlState(1)
    control.register("a0", "h", 2, "i0")
    doc = build_status(tracker, control, weight_version=3, queue_depth=1, queue_capacity=8, stale_after=10.0)
    families = list(status_metrics(doc))
    rows = [(name, kind) for name, kind, *_ in metric_keys.PROMETHEUS]
    rows += [(name, metric_keys.GAUGE) for name, *_ in metric_keys.PROMETHEUS_ACTOR]
    assert [f.name for f in families] == [name for name, _ in rows]
    assert tuple(_exposed(*row) for row in rows) == PROMETHEUS_NAMES
    assert {s.name for f in families for s in f.samples} == set(PROMETHEUS_NAMES)
    values = {(s.name, tuple(s.labels.values())): s.value for f in families for s in f.samples}
    assert values[("physhsi_loss", ("policy_loss",))] == 0.25
    assert values[("physhsi_task_reward_mean", ())] == 0.5 and values[("physhsi_queue_depth", ())] == 1
    assert values[("physhsi_samples_per_second", ("60s",))] == 0.0
    assert values[("physhsi_actor_restarts", ("a0",))] == 0 and values[("physhsi_actors_registered", ())] == 1
    assert math.isnan(values[("physhsi_actor_policy_lag", ("a0",))])  # no fragment yet: unknown
    documented = set(re.findall(r"`([^`\s]+)`", SCHEMA.read_text()))
    for name, kind, _, label, source in metric_keys.PROMETHEUS:
        fields = set(source.values()) if isinstance(source, dict) else {source}
        assert {_exposed(name, kind), *fields} - {""} <= documented, name
        assert all(metric_keys.status_value(doc, path) is not None or "." in path for path in fields), name
        assert not label or label in documented, name


def test_no_status_field_or_prometheus_name_is_spelled_outside_the_module() -> None:
    """The status HTTP module and `physhsi status` take every status field and metric name from it."""
    from launch.cli import status_cmd
    from learner.service.status import http

    fields = _status_fields()
    for module in (http, status_cmd):
        source = inspect.getsource(module)
        strings = {
            node.value
            for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
        }
        assert not strings & fields, (module.__name__, sorted(strings & fields))
        assert not [text for text in strings if text.startswith("physhsi_")], module.__name__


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

"""The run metrics CSV and the training-curves PNG."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from launch.cli.main import main
from physhsi.errors import DataError
from physhsi.run.metrics_log import MetricsLog, read_metrics


def _fill(run: Path, rows: int = 20) -> None:
    log = MetricsLog(run)
    for i in range(rows):
        log.append(
            {
                "samples_trained": 1000 * i,
                "task_reward": 0.1 * i,
                "style_reward": 1.0 - 0.01 * i,
                "disc_demo_acc": 0.9,
                "samples_per_s": 500.0 + i,
                "eval_success": None if i % 5 else 0.05 * i,
                "not_a_column": 3,
            }
        )


def test_log_round_trip_and_resume_appends(tmp_path: Path) -> None:
    _fill(tmp_path, 5)
    MetricsLog(tmp_path).append({"samples_trained": 99})  # a resumed run reuses the header
    data = read_metrics(tmp_path)
    assert data["samples_trained"] == [0, 1000, 2000, 3000, 4000, 99]
    assert data["task_reward"][2] == pytest.approx(0.2)
    assert math.isnan(data["eval_success"][1]) and data["eval_success"][0] == 0.0
    assert "not_a_column" not in data


def test_corrupt_metrics_name_the_line(tmp_path: Path) -> None:
    _fill(tmp_path, 2)
    with (tmp_path / "metrics.csv").open("a") as fh:
        fh.write("1,2\n")
    with pytest.raises(DataError, match="line 4 has 2 cells"):
        read_metrics(tmp_path)
    with pytest.raises(DataError, match="no metrics file"):
        read_metrics(tmp_path / "nope")


def test_plot_writes_a_png_with_curves(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _fill(tmp_path)
    assert main(["plot", str(tmp_path), "--out", str(tmp_path / "c.png")]) == 0
    assert capsys.readouterr().out.strip().endswith("c.png")
    img = np.asarray(Image.open(tmp_path / "c.png").convert("RGB"))
    assert img.shape[0] > 300 and img.shape[1] > 500
    # Curves are drawn in matplotlib's default colour cycle (blue C0 = #1f77b4): some pixels must carry it.
    blue = (np.abs(img.astype(int) - [31, 119, 180]).sum(axis=-1) < 40).sum()
    assert blue > 200


def test_plot_of_missing_run_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", str(tmp_path / "absent")]) == 2
    assert "no metrics file" in capsys.readouterr().err


NEW_COLUMNS = ("episode_length", "episode_length_s", "fall_rate", "disc_demo_logit", "disc_agent_logit",
               "approx_kl", "clip_fraction", "explained_variance", "learning_rate", "action_std")  # fmt: skip


def _status_doc(i: int) -> dict[str, object]:
    """A status document (the driver's input) whose learner reports every training diagnostic."""
    return {
        "samples": {"received": 1200 * i, "trained": 1000 * i, "per_second_10s": 500.0},
        "weight_version": i,
        "updates": i,
        "rewards": {"task_mean": 0.1 * i, "style_mean": 0.5},
        "discriminator": {
            "demo_accuracy": 0.9,
            "agent_accuracy": 0.7,
            "demo_logit": 1.0 + 0.1 * i,
            "agent_logit": -1.0 - 0.1 * i,
        },
        "episodes": {
            "return_mean": 3.0,
            "success_rate": 0.02 * i,
            "episode_length": 60.0 + i,
            "episode_length_s": (60.0 + i) / 30,
            "fall_rate": 0.5 - 0.02 * i,
        },
        "ppo": {
            "approx_kl": 0.01,
            "clip_fraction": 0.1 + 0.01 * i,
            "explained_variance": 0.04 * i,
            "learning_rate": 2e-5,
            "action_std": 0.05,
        },
        "eval": {"success_rate": None},
    }


def _panel_pixels(img: np.ndarray) -> int:
    """Returns how many pixels carry matplotlib's first curve colour (blue C0 = #1f77b4)."""
    return int((np.abs(img.astype(int) - [31, 119, 180]).sum(axis=-1) < 40).sum())


def test_driver_rows_fill_the_new_columns_and_the_plot_draws_them(tmp_path: Path) -> None:
    from launch.driver import _metrics_row
    from physhsi.evaluation.plot import PANELS, plot_run

    log = MetricsLog(tmp_path)
    for i in range(12):
        log.append(_metrics_row(_status_doc(i), float(i)))
    data = read_metrics(tmp_path)
    for name in NEW_COLUMNS:
        assert name in data and not any(math.isnan(v) for v in data[name]), name
    assert data["fall_rate"][3] == pytest.approx(0.44) and data["learning_rate"][0] == pytest.approx(2e-5)
    plotted = {n for _, names, _ in PANELS for n in names}
    assert set(NEW_COLUMNS) <= plotted
    img = np.asarray(Image.open(plot_run(tmp_path, tmp_path / "new.png")).convert("RGB"))
    assert img.shape[0] > 600 and _panel_pixels(img) > 1000  # eleven panels, every one with a blue curve


def test_plot_of_an_old_csv_without_the_new_columns(tmp_path: Path) -> None:
    from launch.driver import _metrics_row
    from physhsi.evaluation.plot import plot_run

    old_columns = (
        "wall_s",
        "samples_trained",
        "task_reward",
        "style_reward",
        "disc_acc_demo",
        "success_rate",
    )
    log = MetricsLog(tmp_path, columns=old_columns)  # a run written before the new columns existed
    for i in range(10):
        doc = _status_doc(i)
        doc.pop("ppo")  # and by an older learner without the section
        log.append(_metrics_row(doc, float(i)))
    data = read_metrics(tmp_path)  # the renamed column comes back under today's key, filled
    assert set(data) == {*old_columns, "disc_demo_acc"} - {"disc_acc_demo"}
    assert data["disc_demo_acc"] == [0.9] * 10
    img = np.asarray(Image.open(plot_run(tmp_path, tmp_path / "old.png")).convert("RGB"))
    assert img.shape[0] > 600 and _panel_pixels(img) > 200


def test_actors_alive_counts_actors_heard_from_recently() -> None:
    from launch.driver import _metrics_row

    doc = _status_doc(1)
    doc["actors"] = [{"id": "a0", "last_seen_age_s": 0.5}, {"id": "a1", "last_seen_age_s": 7.0},
                     {"id": "a2", "last_seen_age_s": 1.9}]  # fmt: skip
    assert _metrics_row(doc, 1.0, fresh_within_s=6.0)["actors_alive"] == 2  # a1 is restarting
    assert _metrics_row(doc, 1.0, fresh_within_s=1.0)["actors_alive"] == 1


def test_a_resumed_run_continues_wall_time_updates_and_samples(tmp_path: Path) -> None:
    from launch.driver import RunOffset, _metrics_row

    log = MetricsLog(tmp_path)
    for i in range(1, 4):  # the first process: 3 rows, then it stops
        log.append(_metrics_row(_status_doc(i), 10.0 * i))
    offset = RunOffset.from_row(MetricsLog(tmp_path).last_row())  # the resumed process reads the file
    assert offset == RunOffset(wall_s=30.0, updates=3, samples_received=3600, samples_trained=3000)
    resumed = MetricsLog(tmp_path)
    resumed.append(_metrics_row(_status_doc(2), 5.0, offset=offset))  # its own counters restart at 0
    data = read_metrics(tmp_path)
    assert data["wall_s"] == [10.0, 20.0, 30.0, 35.0]
    assert data["updates"] == [1.0, 2.0, 3.0, 5.0] and data["samples_trained"][-1] == 5000.0
    assert RunOffset.from_row(None) == RunOffset()

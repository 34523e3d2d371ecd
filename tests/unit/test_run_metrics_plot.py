"""The run metrics CSV and the training-curves PNG."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from physhsi.cli.main import main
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
                "disc_acc_demo": 0.9,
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

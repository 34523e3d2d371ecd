"""`physhsi train` end to end on a real local Ray cluster: learner service + rollout actors + run dir + resume."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
import yaml

from launch.driver import TrainOptions, resume_config, train
from launch.periodic_eval import PeriodicEval
from physhsi.config import load_config
from physhsi.run.metrics_log import read_metrics

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def test_train_writes_a_resumable_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = load_config("configs/smoke.yaml", [f"learner.run_dir={tmp_path}", "service.token=s3cret"])
    first = train(cfg, TrainOptions(max_updates=2, progress_every_s=1.0))
    out = capsys.readouterr().out
    assert first.updates >= 2 and first.weight_version >= 2 and first.actor_failures == []
    assert "samples" in out and "disc acc" in out and "actors 1/1" in out
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved["ppo"]["policy_hidden"] == [32, 32]
    assert saved["service"]["token"] == ""  # the secret never lands in the run directory
    assert load_config(tmp_path / "config.yaml", ["service.token=s3cret"]) == cfg
    assert first.last_checkpoint is not None and Path(first.last_checkpoint).is_file()
    rows = read_metrics(tmp_path)
    assert rows["samples_trained"][-1] > 0

    reports: list[tuple[float, int]] = []
    evaluator = PeriodicEval(
        cfg, every_s=3600, trials=2, report=lambda r, n: reports.append((r, n)), seconds=1.0
    )
    rate = evaluator.evaluate_once()
    assert rate is not None and 0.0 <= rate <= 1.0 and reports == [(rate, 2)]
    printed = capsys.readouterr().out
    assert "[eval] ckpt_" in printed and "falls" in printed and "closest to the target" in printed
    assert evaluator.evaluate_once() is None  # the same checkpoint is not evaluated twice

    again = resume_config(tmp_path, ["service.token=s3cret"])
    second = train(again, TrainOptions(max_updates=first.updates + 2, resume=True, progress_every_s=1.0))
    assert second.weight_version > first.weight_version  # continued from the checkpoint, versions monotonic
    assert second.updates >= first.updates + 2
    assert len(read_metrics(tmp_path)["samples_trained"]) > len(rows["samples_trained"])


def test_stop_event_drains_and_checkpoints(tmp_path: Path) -> None:
    cfg = load_config("configs/smoke.yaml", [f"learner.run_dir={tmp_path}"])
    stop = threading.Event()
    result: dict[str, object] = {}

    def run() -> None:
        result["r"] = train(cfg, TrainOptions(progress_every_s=1.0), stop)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((tmp_path / "checkpoints").glob("*.pt")):
        time.sleep(0.5)
    stop.set()  # what Ctrl-C does
    thread.join(timeout=120)
    assert not thread.is_alive()
    r = result["r"]
    assert r.updates >= 1  # type: ignore[attr-defined]
    assert r.last_checkpoint is not None  # type: ignore[attr-defined]

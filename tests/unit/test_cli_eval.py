"""Where the periodic evaluation runs: `physhsi learner --eval-every` runs it (and the preview) in the learner's
process; `physhsi train --learner HOST:PORT --eval-every` says once that it is ignored there, and why.
The real learner run is tests/integration/test_service_cli.py."""

from __future__ import annotations

import argparse
import types
from pathlib import Path

import pytest

import launch.driver
from launch.cli import learner_cmd
from launch.cli.common import parse_duration
from launch.cli.main import main
from launch.periodic_eval import PeriodicEval
from physhsi.config import load_config
from physhsi.errors import ConfigError


class _Stop(Exception):
    """Raised where the test has seen enough (instead of starting Ray)."""


def _train(argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> list[str]:
    """Runs `physhsi train ARGV` up to the Ray start; returns its stderr lines."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # restored afterwards: `train --eval-every` sets a default

    def no_ray(*_: object) -> None:
        raise _Stop("no Ray in a unit test")

    monkeypatch.setattr(launch.driver, "_start_ray", no_ray)
    assert main(["train", "--config", "configs/smoke.yaml", *argv]) == 1
    return capsys.readouterr().err.strip().splitlines()


def test_train_with_a_remote_learner_warns_once_that_eval_runs_there(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--run-dir", str(tmp_path), "--learner", "10.0.0.7:50051", "--eval-every", "10m"]
    err = _train(argv, monkeypatch, capsys)
    warnings = [line for line in err if "--eval-every" in line]
    assert len(warnings) == 1, err
    assert (
        "ignored with --learner 10.0.0.7:50051" in warnings[0]
        and "physhsi learner --eval-every" in warnings[0]
    )
    assert "no Ray in a unit test" in err[-1]  # it went on to start the run


def test_train_with_its_own_learner_does_not_warn(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _train(["--run-dir", str(tmp_path), "--eval-every", "10m"], monkeypatch, capsys)
    assert not [line for line in err if "--eval-every" in line], err


def _learner_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    learner_cmd.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_learner_eval_every_starts_the_evaluation_on_the_service(capsys: pytest.CaptureFixture[str]) -> None:
    cfg = load_config("configs/smoke.yaml")
    added: list[object] = []
    service = types.SimpleNamespace(
        tracker=types.SimpleNamespace(eval_result=lambda rate, trials: None),
        previews=types.SimpleNamespace(add=added.append),
    )
    assert learner_cmd._start_eval(_learner_args(), cfg, service) is None  # off without --eval-every
    evaluator = learner_cmd._start_eval(
        _learner_args("--eval-every", "90s", "--eval-trials", "4"), cfg, service
    )
    try:
        assert isinstance(evaluator, PeriodicEval) and evaluator._thread.is_alive()
        assert (evaluator.every_s, evaluator.trials) == (90.0, 4)
        assert evaluator.report == service.tracker.eval_result and evaluator.preview == service.previews.add
    finally:
        assert evaluator is not None
        evaluator.stop()
    assert "periodic eval every 90 s: 4 trials and a policy preview" in capsys.readouterr().out
    quiet = learner_cmd._start_eval(_learner_args("--eval-every", "1m", "--no-preview"), cfg, service)
    assert quiet is not None and quiet.preview is None
    quiet.stop()


def test_learner_refuses_eval_every_with_the_sink_core() -> None:
    with pytest.raises(ConfigError, match="sink"):
        learner_cmd.run(_learner_args("--core", "sink", "--eval-every", "1m"))


def test_durations_parse_for_both_commands() -> None:
    assert parse_duration("30s") == 30.0 and parse_duration("1h30m") == 5400.0
    assert _learner_args("--eval-every", "2m").eval_every == 120.0
    with pytest.raises(ConfigError):
        parse_duration("soon")

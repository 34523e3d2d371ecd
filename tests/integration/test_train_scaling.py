"""`physhsi scale` changes the actor count of a running `physhsi train` job live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from launch.cli.main import main
from physhsi.config import load_config
from tests.support.train_support import TrainThread, rollout_actor_pids, wait_for

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def _live_actors(status: dict) -> int:
    return sum(1 for a in status["actors"] if not a["stale"])


def test_scale_up_and_down_without_restart(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from transport.client import LearnerClient

    run = TrainThread(load_config("configs/smoke.yaml", [f"learner.run_dir={tmp_path}"]))
    try:
        addr = run.learner_address()
        client = LearnerClient(addr)
        wait_for(lambda: _live_actors(client.status()) == 1, 90, "the first actor")
        assert main(["scale", "--actors", "2", "--learner", addr]) == 0
        assert "desired actors 2" in capsys.readouterr().out
        wait_for(lambda: _live_actors(client.status()) == 2, 90, "status to show 2 actors")
        assert len(rollout_actor_pids()) == 2
        # actors run at the driver's priority, not Ray's default nice 15 (they are the throughput)
        mine = os.getpriority(os.PRIO_PROCESS, 0)
        assert [os.getpriority(os.PRIO_PROCESS, p) for p in rollout_actor_pids()] == [mine, mine]
        assert main(["scale", "--actors", "1", "--learner", addr]) == 0
        wait_for(lambda: len(rollout_actor_pids()) == 1, 60, "one actor process to remain")
        assert client.status()["control"]["desired_actors"] == 1
        client.close()
    finally:
        result = run.stop()
    assert result.actor_failures == []


def test_scale_needs_something_to_change(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scale"]) == 2
    assert "nothing to change" in capsys.readouterr().err

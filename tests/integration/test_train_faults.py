"""Fault tolerance of `physhsi train` on a real local Ray cluster: a SIGKILLed actor comes back."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

import pytest

from physhsi.config import load_config
from tests.support.train_support import TrainThread, rollout_actor_pids, wait_for

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def test_sigkilled_actor_is_restarted_and_training_continues(tmp_path: Path) -> None:
    from transport.client import LearnerClient

    run = TrainThread(load_config("configs/smoke.yaml", [f"learner.run_dir={tmp_path}"]))
    try:
        pid = wait_for(rollout_actor_pids, 90, "a rollout actor process")[0]
        client = LearnerClient(run.learner_address())
        wait_for(lambda: client.status()["updates"] >= 1, 120, "the first update")
        os.kill(pid, signal.SIGKILL)
        wait_for(lambda: [p for p in rollout_actor_pids() if p != pid], 90, "a restarted actor process")

        def restarted() -> dict[str, Any] | None:
            s = client.status()
            return s if s["actors"] and s["actors"][0]["restarts"] >= 1 else None

        updates_after_restart = wait_for(restarted, 90, "status to show the restart")["updates"]
        wait_for(lambda: client.status()["updates"] > updates_after_restart, 120, "updates after the restart")
        assert client.status()["fragments"].get("rejected", 0) == 0  # nothing partial or malformed arrived
        client.close()
    finally:
        result = run.stop()
    assert result.actor_failures == []

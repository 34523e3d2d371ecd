"""Fault tolerance of `physhsi train` on a real local Ray cluster: a SIGKILLed actor comes back."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from learner.driver import TrainOptions, train
from physhsi.config import load_config

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def rollout_actor_pids() -> list[int]:
    """Returns pids of live Ray rollout actor processes (Ray titles them `ray::RolloutActorImpl...`)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if cmd.startswith(b"ray::RolloutActorImpl"):
            pids.append(int(entry.name))
    return pids


def wait_for(cond: Callable[[], Any], timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def test_sigkilled_actor_is_restarted_and_training_continues(tmp_path: Path) -> None:
    from learner.service.client import LearnerClient

    cfg = load_config("configs/smoke.yaml", [f"learner.run_dir={tmp_path}", "service.grpc_port=0"])
    stop = threading.Event()
    box: dict[str, Any] = {}
    thread = threading.Thread(
        target=lambda: box.update(r=train(cfg, TrainOptions(progress_every_s=2.0), stop))
    )
    thread.start()
    try:
        pid = wait_for(lambda: rollout_actor_pids(), 90, "a rollout actor process")[0]
        addr = wait_for(lambda: _grpc_address(tmp_path), 30, "the learner address")
        client = LearnerClient(addr)
        wait_for(lambda: client.status()["updates"] >= 1, 120, "the first update")
        os.kill(pid, signal.SIGKILL)
        new_pid = wait_for(lambda: [p for p in rollout_actor_pids() if p != pid], 90, "a restarted actor")[0]
        assert new_pid != pid

        def restarted() -> dict[str, Any] | None:
            s = client.status()
            return s if s["actors"] and s["actors"][0]["restarts"] >= 1 else None

        status = wait_for(restarted, 90, "status to show the restart")
        updates_after_restart = status["updates"]
        wait_for(lambda: client.status()["updates"] > updates_after_restart, 120, "updates after the restart")
        final = client.status()
        assert final["fragments"].get("rejected", 0) == 0  # nothing partial or malformed reached the learner
        client.close()
    finally:
        stop.set()
        thread.join(timeout=120)
    assert box["r"].actor_failures == []


def _grpc_address(run_dir: Path) -> str | None:
    """Returns the learner address the driver printed into the run dir, if any."""
    path = run_dir / "learner_address"
    return path.read_text().strip() if path.exists() else None

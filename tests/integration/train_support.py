"""Helpers for tests that run `physhsi train` in a thread on a real local Ray cluster."""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from learner.driver import TrainOptions, TrainResult, train
from physhsi.config import Config

MARKER_VAR = "PHYSHSI_TEST_MARKER"


def rollout_actor_pids() -> list[int]:
    """Returns pids of live Ray rollout actors started by this test process's Ray cluster.

    Ray titles actor processes `ray::RolloutActorImpl...`; they inherit the driver's environment, so the
    marker set by `TrainThread` tells ours from any other Ray job on the machine.
    """
    marker = f"{MARKER_VAR}={os.environ.get(MARKER_VAR, '')}".encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes()
            if not cmd.startswith(b"ray::RolloutActorImpl"):
                continue
            state = (entry / "stat").read_text().split(")")[-1].split()[0]
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if state != "Z" and marker in environ:
            pids.append(int(entry.name))
    return pids


def wait_for(
    cond: Callable[[], Any], timeout: float, what: str, tolerate: tuple[type[Exception], ...] = ()
) -> Any:
    """Polls `cond` every 0.5 s until it returns something truthy (returned) or `timeout` s pass.

    Exceptions of the `tolerate` types (e.g. a learner that is restarting) count as "not yet".
    """
    deadline = time.monotonic() + timeout
    last_exc: Exception | None = None
    while time.monotonic() < deadline:
        try:
            value = cond()
            if value:
                return value
        except tolerate as exc:
            last_exc = exc
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last error: {last_exc})")


class TrainThread:
    """`train(cfg)` in a background thread; `stop()` does what Ctrl-C does and returns the result."""

    def __init__(self, cfg: Config, opts: TrainOptions | None = None) -> None:
        self.cfg = cfg
        os.environ[MARKER_VAR] = uuid.uuid4().hex  # inherited by the Ray processes this driver starts
        self.event = threading.Event()
        self.box: dict[str, TrainResult] = {}
        opts = opts or TrainOptions(progress_every_s=2.0)
        self.thread = threading.Thread(target=lambda: self.box.update(r=train(cfg, opts, self.event)))
        self.thread.start()

    def learner_address(self, timeout: float = 60.0) -> str:
        """Returns the learner gRPC address the driver wrote into the run dir."""
        path = Path(self.cfg.learner.run_dir) / "learner_address"
        wait_for(path.exists, timeout, "the learner address file")
        return path.read_text().strip()

    def stop(self, timeout: float = 120.0) -> TrainResult:
        """Stops training, waits for the driver to finish, returns its result."""
        self.event.set()
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "driver did not stop"
        return self.box["r"]

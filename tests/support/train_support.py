"""Helpers for tests that run `physhsi train` in a thread on a real local Ray cluster."""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from launch.driver import TrainOptions, TrainResult, train
from physhsi.config import Config

MARKER_VAR = "PHYSHSI_TEST_MARKER"


def marked_processes(marker: str, cwd: Path | None = None) -> dict[int, bytes]:
    """Returns {pid: cmdline} of the live (not zombie) processes whose environment has MARKER_VAR=`marker`
    or, with `cwd`, whose working directory is `cwd`.

    A driver started with a fresh marker (and in a fresh directory) passes both to everything it starts:
    Ray's raylet, its agents and workers inherit them, which tells that driver's processes from any others.
    The directory is the surer sign: a process that retitles itself (Ray's `ray::DashboardAgent`) may
    overwrite the memory /proc/PID/environ shows.
    """
    tag = f"{MARKER_VAR}={marker}".encode()
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            state = (entry / "stat").read_text().rsplit(")", 1)[-1].split()[0]
            here = cwd is not None and os.readlink(entry / "cwd") == str(cwd)
            if state in ("Z", "X") or not (here or tag in (entry / "environ").read_bytes().split(b"\0")):
                continue
            found[int(entry.name)] = (entry / "cmdline").read_bytes()
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return found


def rollout_actor_pids() -> list[int]:
    """Returns pids of live Ray rollout actors started by this test process's Ray cluster.

    Ray titles actor processes `ray::RolloutActorImpl...`; they inherit the driver's environment, so the
    marker set by `TrainThread` tells ours from any other Ray job on the machine.
    """
    procs = marked_processes(os.environ.get(MARKER_VAR, ""))
    return [pid for pid, cmd in procs.items() if cmd.startswith(b"ray::RolloutActorImpl")]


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


@pytest.fixture
def ray_tmp(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A private, short Ray temp dir (Ray's socket paths must stay under 107 characters), and no
    RAY_ADDRESS: the test's `physhsi train` starts its own local cluster, never joins someone else's."""
    temp = Path(tempfile.mkdtemp(prefix="r18-"))
    monkeypatch.setenv("RAY_TMPDIR", str(temp))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)  # never join a cluster someone else started
    yield temp
    shutil.rmtree(temp, ignore_errors=True)

"""Fault tolerance with real processes: `physhsi learner` and `physhsi actor` as separate OS processes.

- the learner is SIGKILLed and restarted from its last checkpoint: the actor reconnects by itself and
  weight versions stay monotonic;
- in Redis mode, redis-server restarts mid-run: weight broadcast resumes;
- a stalled actor (SIGSTOP) is marked stale in status and does not block updates.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support import train_support
from tests.support.redis_server import RedisServer, free_port, redis_server  # noqa: F401  (fixture)

pytestmark = [pytest.mark.slow]
PHYSHSI = str(Path(sys.executable).parent / "physhsi")
SMOKE = ["--config", "configs/smoke.yaml", "--set", "task.episode_seconds=1.0"]


class Procs:
    """Starts processes in their own process groups and kills every group at the end."""

    def __init__(self, logdir: Path) -> None:
        self.logdir = logdir
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        log = (self.logdir / f"{name}.log").open("ab")
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "osmesa"), OMP_NUM_THREADS="1")
        proc = subprocess.Popen(
            [PHYSHSI, *args], stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
        self.procs.append(proc)
        return proc

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.kill_all()


def status(port: int) -> dict[str, Any]:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=5) as resp:
        return json.loads(resp.read())


def wait_for(cond: Callable[[], Any], timeout: float, what: str) -> Any:
    """`train_support.wait_for` that keeps polling through errors: learners here get killed and restarted."""
    return train_support.wait_for(cond, timeout, what, tolerate=(Exception,))


def learner_args(grpc: int, http: int, run_dir: Path, *extra: str) -> list[str]:
    return [
        "learner",
        *SMOKE,
        "--grpc-port",
        str(grpc),
        "--status-port",
        str(http),
        "--run-dir",
        str(run_dir),
        *extra,
    ]


def test_learner_killed_and_resumed_actor_reconnects(procs: Procs, tmp_path: Path) -> None:
    grpc, http = free_port(), free_port()
    procs.start("learner1", *learner_args(grpc, http, tmp_path / "run"))
    actor = procs.start("actor", "actor", *SMOKE, "--learner", f"127.0.0.1:{grpc}", "--id", "a0")
    wait_for(lambda: list((tmp_path / "run" / "checkpoints").glob("*.pt")), 120, "a first checkpoint")
    before = status(http)["weight_version"]
    os.killpg(procs.procs[0].pid, signal.SIGKILL)
    procs.procs[0].wait(timeout=10)
    time.sleep(1.0)
    procs.start("learner2", *learner_args(grpc, http, tmp_path / "run", "--resume"))
    first = wait_for(lambda: status(http), 60, "the restarted learner")
    assert first["weight_version"] > before  # resumed above every version published before the kill
    wait_for(lambda: status(http)["samples"]["accepted"] > 0, 120, "fragments from the reconnected actor")
    wait_for(lambda: status(http)["updates"] >= 1, 120, "an update after restart")
    after = status(http)
    assert after["weight_version"] > first["weight_version"]
    assert actor.poll() is None  # the same actor process reconnected by itself
    assert after["fragments"].get("rejected", 0) == 0


@pytest.mark.redis
def test_redis_restart_mid_run_broadcast_resumes(
    procs: Procs,
    tmp_path: Path,
    redis_server: RedisServer,  # noqa: F811  (the fixture imported above)
) -> None:
    grpc, http = free_port(), free_port()
    url = redis_server.url
    procs.start("learner", *learner_args(grpc, http, tmp_path / "run", "--redis-url", url))
    procs.start("actor", "actor", *SMOKE, "--learner", f"127.0.0.1:{grpc}", "--redis-url", url, "--id", "a0")

    def actor_version() -> int:
        rows = status(http)["actors"]
        return int(rows[0]["policy_version"]) if rows and rows[0]["policy_version"] is not None else -1

    wait_for(lambda: actor_version() >= 2, 120, "the actor to use broadcast weights")
    redis_server.restart(downtime=1.0)
    v_restart = status(http)["weight_version"]
    wait_for(lambda: actor_version() > v_restart, 120, "weights newer than the restart to reach the actor")
    assert int(redis_server.client().get("physhsi:weights:version")) >= v_restart


def test_stalled_actor_is_marked_stale_and_does_not_block(procs: Procs, tmp_path: Path) -> None:
    grpc, http = free_port(), free_port()
    procs.start(
        "learner", *learner_args(grpc, http, tmp_path / "run", "--set", "actors.stale_after_seconds=3")
    )
    procs.start("actor-a", "actor", *SMOKE, "--learner", f"127.0.0.1:{grpc}", "--id", "healthy")
    stalled = procs.start("actor-b", "actor", *SMOKE, "--learner", f"127.0.0.1:{grpc}", "--id", "stalled")
    wait_for(
        lambda: len(status(http)["actors"]) == 2 and status(http)["updates"] >= 1, 120, "two actors training"
    )
    os.killpg(stalled.pid, signal.SIGSTOP)
    try:

        def stale_row() -> dict[str, Any] | None:
            rows = {r["id"]: r for r in status(http)["actors"]}
            return rows if rows["stalled"]["stale"] and not rows["healthy"]["stale"] else None

        wait_for(stale_row, 30, "the stalled actor to be marked stale")
        updates = status(http)["updates"]
        wait_for(lambda: status(http)["updates"] >= updates + 2, 90, "updates to continue without it")
    finally:
        os.killpg(stalled.pid, signal.SIGCONT)

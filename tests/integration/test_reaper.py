"""The driver's reaper ends what a SIGKILLed driver leaves behind, and nothing after a clean stop: with a
stand-in driver, and with a real `physhsi train` and its local Ray cluster (slow)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pytest

from physhsi.run.reaper import _stat
from tests.support.train_support import MARKER_VAR, marked_processes, wait_for

# A stand-in for `physhsi train`: starts the reaper, then a child ("raylet") whose own child ("agent")
# ignores SIGTERM, like Ray's DashboardAgent. Prints "child grandchild" pids, then waits (or, with
# 'clean', stops the reaper and exits normally).
DRIVER = """
import subprocess, sys, time
from physhsi.run.reaper import spawn_reaper, stop_reaper
reaper = spawn_reaper(poll_s=0.2)
agent = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(120)"
raylet = f"import subprocess, sys, time; g = subprocess.Popen([sys.executable, '-c', {agent!r}]); " \\
    "print(g.pid, flush=True); time.sleep(120)"
child = subprocess.Popen([sys.executable, "-c", raylet], stdout=subprocess.PIPE, text=True)
print(child.pid, child.stdout.readline().strip(), reaper.pid, flush=True)
time.sleep(1.0)  # the reaper has looked at the tree a few times
if sys.argv[1] == "clean":
    stop_reaper(reaper)
    print("stopped", flush=True)
time.sleep(120)
"""


def _alive(pid: int) -> bool:
    return _stat(pid) is not None


def _start(tmp_path: Path, mode: str) -> tuple[subprocess.Popen[str], list[int]]:
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path.cwd()), os.environ.get("PYTHONPATH", "")])}
    driver = subprocess.Popen([sys.executable, str(script), mode], stdout=subprocess.PIPE, text=True, env=env)
    assert driver.stdout is not None
    pids = [int(p) for p in driver.stdout.readline().split()]
    assert len(pids) == 3, pids
    return driver, pids


def _kill(pids: list[int]) -> None:
    for pid in pids:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)


def test_sigkilled_driver_leaves_no_orphans(tmp_path: Path) -> None:
    driver, (child, grandchild, reaper) = _start(tmp_path, "wait")
    try:
        time.sleep(1.5)
        driver.kill()  # what `kill -9` of physhsi train does: the children are not told
        driver.wait()
        os.kill(child, signal.SIGKILL)  # the "raylet" dies too; its child is now an orphan of init
        wait_for(lambda: not _alive(grandchild), 15, "the reaper to end the orphaned SIGTERM-proof agent")
        wait_for(lambda: not _alive(reaper), 10, "the reaper to exit")
    finally:
        _kill([child, grandchild, reaper])


def test_a_clean_stop_signals_nothing(tmp_path: Path) -> None:
    driver, (child, grandchild, reaper) = _start(tmp_path, "clean")
    try:
        assert driver.stdout is not None and driver.stdout.readline().strip() == "stopped"
        assert not _alive(reaper)
        driver.kill()
        driver.wait()
        time.sleep(1.0)
        assert _alive(child) and _alive(grandchild)  # nobody was watching any more
    finally:
        _kill([child, grandchild, reaper])


# What Ray leaves behind without the reaper, by cmdline: the agents are children of the raylet.
RAY_PARTS = {
    "raylet": b"/raylet/raylet",
    "gcs_server": b"/gcs/gcs_server",
    "dashboard": b"ray/dashboard/dashboard.py",
    "dashboard agent": b"ray::DashboardAgent",
    "runtime-env agent": b"ray::RuntimeEnvAgent",
}


REAP_BOUND_S = 30.0


def _ray_parts(marker: str, root: Path) -> set[str]:
    """Returns the names of the RAY_PARTS running with `marker` in their environment or in `root`."""
    cmds = marked_processes(marker, root).values()
    return {name for name, tag in RAY_PARTS.items() if any(tag in cmd for cmd in cmds)}


def _train(root: Path, marker: str) -> subprocess.Popen[bytes]:
    """Starts `physhsi train` on configs/smoke.yaml in `root` (its working directory, which every process
    it starts inherits), with its own Ray temp dir, run dir and free ports."""
    env = {
        **os.environ,
        MARKER_VAR: marker,
        "RAY_TMPDIR": str(root),  # its own Ray sessions: nothing shared with another run's cluster
        "PYTHONPATH": os.pathsep.join([str(Path.cwd()), os.environ.get("PYTHONPATH", "")]),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa"),
    }
    cmd = [sys.executable, "-m", "launch.cli.main", "train", "--config", str(Path.cwd() / "configs/smoke.yaml"),
           "--run-dir", str(root / "run"), "--duration", "10m", "--progress-every", "60"]  # fmt: skip
    with open(root / "train.log", "wb") as log:  # the child keeps its own descriptor
        return subprocess.Popen(
            cmd, cwd=root, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT
        )


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.timeout(480)
def test_sigkilled_physhsi_train_leaves_no_ray_processes() -> None:
    """Before the reaper, Ray's dashboard and runtime-env agents outlived a `kill -9` of the driver."""
    marker = uuid.uuid4().hex  # every process of this run, and only those, carries it
    root = Path(tempfile.mkdtemp(prefix="rp-", dir="/tmp"))  # short: Ray's socket paths have a length limit
    train = _train(root, marker)

    def up() -> bool:
        assert train.poll() is None, (root / "train.log").read_text(errors="replace")[-3000:]
        return (root / "run" / "learner_address").exists() and _ray_parts(marker, root) >= {
            "raylet", "dashboard agent", "runtime-env agent"}  # fmt: skip

    try:
        wait_for(up, 240, "physhsi train to start Ray and the learner")
        time.sleep(5.0)  # the reaper (a look every 1 s) has seen the whole tree
        train.kill()  # SIGKILL: nothing in the driver runs, only the reaper can clean up
        train.wait(timeout=30)
        # Ray 2.58's agents notice the dead raylet at once but then spend 60 s failing to tell the dead GCS
        # (publish_error_to_driver's fixed timeout), and have been seen alive for minutes: gone within
        # REAP_BOUND_S (< 60 s) means the reaper ended them, which takes it about poll 1 s + grace 3 s.
        deadline = time.monotonic() + REAP_BOUND_S
        while left := _ray_parts(marker, root):
            assert time.monotonic() < deadline, f"still running after the driver's SIGKILL: {sorted(left)}"
            time.sleep(0.5)
    finally:
        if train.poll() is None:
            train.kill()
            train.wait(timeout=30)
        for pid in marked_processes(marker, root):  # whatever is left of this run (marker and dir are unique)
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(autouse=True)
def _linux_only() -> None:
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")

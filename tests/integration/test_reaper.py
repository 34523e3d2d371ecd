"""The driver's reaper ends what a SIGKILLed driver leaves behind, and nothing after a clean stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from train_support import wait_for

from physhsi.run.reaper import _stat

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


@pytest.fixture(autouse=True)
def _linux_only() -> None:
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")

"""A watchdog that cleans up a SIGKILLed driver's process tree (Linux /proc).

When `physhsi train` is SIGKILLed, the Ray processes it started mostly exit by themselves, but Ray 2.x's
DashboardAgent and RuntimeEnvAgent (children of the raylet, started even with include_dashboard=False)
are re-parented to init and live on, ignoring SIGTERM. The driver therefore starts this reaper as a
separate process before Ray: it remembers the driver's descendants (pid + start time, refreshed every
`poll_s` seconds) and, once the driver is gone, sends them SIGTERM, then SIGKILL after `grace_s`.

It never signals a process that was not a descendant of the driver at its last look, and compares start
times, so a recycled pid is left alone. A clean driver exit stops the reaper first (SIGTERM), which then
exits without touching anything. Run: `python -m physhsi.run.reaper DRIVER_PID [POLL_S]`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PROC = Path("/proc")


def _stat(pid: int) -> tuple[int, int] | None:
    """Returns (parent pid, start time in clock ticks) of `pid`, None when it is gone or a zombie."""
    try:
        fields = (PROC / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Returns {pid: start time} of every live process below `root` (not `root` itself)."""
    parents: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for entry in PROC.iterdir():
        if entry.name.isdigit() and (info := _stat(int(entry.name))) is not None:
            parents.setdefault(info[0], []).append(int(entry.name))
            starts[int(entry.name)] = info[1]
    found: dict[int, int] = {}
    todo = list(parents.get(root, []))
    while todo:
        pid = todo.pop()
        if pid not in found and pid in starts:
            found[pid] = starts[pid]
            todo.extend(parents.get(pid, []))
    return found


def _signal_all(known: dict[int, int], sig: int) -> list[int]:
    """Sends `sig` to each process in `known` that still runs with the same start time; returns those pids."""
    hit = []
    for pid, start in known.items():
        info = _stat(pid)
        if info is not None and info[1] == start:
            try:
                os.kill(pid, sig)
                hit.append(pid)
            except OSError:
                pass  # exited meanwhile
    return hit


def reap(driver: int, poll_s: float = 1.0, grace_s: float = 3.0) -> list[int]:
    """Watches `driver` until it is gone, then ends its last known descendants; returns the pids signalled."""
    me = os.getpid()
    driver_stat = _stat(driver)
    known: dict[int, int] = {}
    while driver_stat is not None and _stat(driver) == driver_stat:
        known = {p: s for p, s in descendants(driver).items() if p != me}
        time.sleep(poll_s)
    hit = _signal_all(known, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    while hit and time.monotonic() < deadline and _signal_all(known, 0):
        time.sleep(0.1)
    _signal_all(known, signal.SIGKILL)  # Ray's agents ignore SIGTERM
    return sorted(hit)


def spawn_reaper(driver: int | None = None, poll_s: float = 1.0) -> subprocess.Popen[bytes]:
    """Starts the reaper for `driver` (default: this process) in its own session; returns its handle.

    Its own session keeps a terminal's Ctrl-C (sent to the foreground group) from killing it first.
    """
    cmd = [sys.executable, "-m", "physhsi.run.reaper", str(driver or os.getpid()), str(poll_s)]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)


def stop_reaper(proc: subprocess.Popen[bytes]) -> None:
    """Ends a reaper after a clean shutdown (it exits without signalling anything)."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()


def main(argv: list[str]) -> int:
    """Entry point: `reaper DRIVER_PID [POLL_S]`; returns 0."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # the driver's "all is well, go away"
    reap(int(argv[0]), float(argv[1]) if len(argv) > 1 else 1.0)
    return 0


if __name__ == "__main__":  # pragma: no cover - runs as a subprocess
    sys.exit(main(sys.argv[1:]))

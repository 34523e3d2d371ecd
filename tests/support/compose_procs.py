"""Process bookkeeping for the compose emulation (tests/support/compose_emulator.py): each started
service process leads its own process group; its descendants are recorded by (pid, start time) from /proc
while it runs, so that stopping it reaches a child that left the group and never a process that merely
reused a pid. Nothing here signals a process this test did not start.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

# pid -> (parent pid, process group id, start time in clock ticks since boot, state letter)
ProcTable = Mapping[int, tuple[int, int, int, str]]


def proc_table() -> dict[int, tuple[int, int, int, str]]:
    """Returns {pid: (ppid, pgid, start time in ticks, state)} for every process, read from /proc."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:  # exited while we listed
            continue
        rest = stat[stat.rindex(")") + 2 :].split()  # the command name may contain spaces and parens
        table[int(entry)] = (int(rest[1]), int(rest[2]), int(rest[19]), rest[0])
    return table


def alive(pid: int, start: int, table: ProcTable | None = None) -> bool:
    """Returns whether process `pid` that started at `start` ticks still runs (zombies, reused pids: no)."""
    info = (proc_table() if table is None else table).get(pid)
    return info is not None and info[2] == start and info[3] != "Z"


@dataclass
class Proc:
    """One started service process (leader of its own process group) and what it spawned."""

    service: str
    argv: list[str]
    popen: subprocess.Popen[bytes]
    log: Path
    seen: dict[int, int] = field(default_factory=dict)  # pid -> start time: the leader and descendants

    def __post_init__(self) -> None:
        info = proc_table().get(self.popen.pid)
        if info is not None:
            self.seen[self.popen.pid] = info[2]

    def record(self, table: ProcTable) -> None:
        """Adds every live descendant of the recorded processes, and every member of the group while
        the leader runs (so the pgid cannot have been reused), to `seen`."""
        group = self.popen.pid if self.popen.poll() is None else None
        while True:
            known = {pid for pid, start in self.seen.items() if alive(pid, start, table)}
            new = {pid: info[2] for pid, info in table.items() if pid not in self.seen
                   and info[3] != "Z" and (info[0] in known or info[1] == group)}  # fmt: skip
            if not new:
                return
            self.seen.update(new)

    def running(self, table: ProcTable) -> list[int]:
        """Returns the recorded pids that still run."""
        return [pid for pid, start in self.seen.items() if alive(pid, start, table)]

    def signal(self, sig: signal.Signals, table: ProcTable) -> None:
        """Sends `sig` to the group while it is provably ours (leader unreaped, or a recorded member in
        it alive); SIGKILL also goes to every recorded descendant that still runs outside it."""
        leader = self.popen.pid
        members = [p for p in self.running(table) if table[p][1] == leader]
        if self.popen.poll() is None or members:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(leader, sig)
        if sig == signal.SIGKILL:
            for pid in self.running(table):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)


def stop_all(procs: Sequence[Proc], grace: Mapping[int, float]) -> None:
    """SIGTERMs every proc's group at once, waits until all have exited or each one's grace (s, keyed by
    leader pid) is over, then SIGKILLs what is left of it; reaps the leaders."""
    table = proc_table()
    for proc in procs:
        proc.record(table)
        proc.signal(signal.SIGTERM, table)
    start = time.monotonic()
    pending = list(procs)
    while pending:
        time.sleep(0.1)
        table = proc_table()
        for proc in list(pending):
            proc.popen.poll()  # reap the leader as soon as it exits
            if not proc.running(table):
                pending.remove(proc)
            elif time.monotonic() - start > grace[proc.popen.pid]:
                proc.signal(signal.SIGKILL, table)
                pending.remove(proc)
    for proc in procs:
        proc.popen.wait(timeout=30)

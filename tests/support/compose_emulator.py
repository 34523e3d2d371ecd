"""Runs docker-compose.yml's services as local processes: the compose emulation used when no Docker engine
is available (tests/integration/test_compose_emulation.py).

Each service's `command:` (list form, interpolated from an env file exactly as `docker compose` does, via
tests/support/deploy_support.py) is started as-is with `subprocess.Popen`, in its own process group, logging
to `<workdir>/logs/<service>-<n>.log`. What a container gets from its image and network is emulated:

- the image (deploy/Dockerfile): WORKDIR is the repository, its ENV is applied (with WORKDIR paths mapped
  to the repository, so `PATH` finds `.venv/bin/physhsi` and `.venv/bin/ray`; HOME becomes a fresh folder),
  and files the Dockerfile COPYs into /usr/local/bin (`physhsi-healthcheck`) run from their source;
- volumes: a bind mount's target path is replaced by its source, a named volume's by `<workdir>/volumes/N`;
- the network: every service host name becomes 127.0.0.1, and every port a service listens on (its
  published container ports, its own `--...port` / `-p` flags, every `service:port` another service
  names) gets one free loopback port, rewritten consistently in commands, health checks and environment.
  Without NAT a published host port equals that free port;
- ports a program opens by default without a flag in the command get that flag added (IMPLICIT_PORTS),
  and `ray start --head` gets EMULATION_FLAGS plus its own --temp-dir: without it the head registers
  itself in /tmp/ray/ray_current_cluster, and every plain `ray.init()` on this machine would join it.

Start order follows `depends_on` (service_started / service_healthy / service_completed_successfully);
services whose dependencies are met start together, as compose does. `healthcheck.test` runs locally
(rewritten the same way) with its own `timeout`, polled every POLL_S rather than every `interval`.
`down()` terminates every process group it started (SIGTERM, then SIGKILL after the grace period) and any
recorded descendant that left its group; it never signals a process it did not start.
"""

from __future__ import annotations

import graphlib
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests.support import deploy_support
from tests.support.compose_procs import Proc, proc_table, stop_all

REPO = Path(__file__).resolve().parents[2]
POLL_S = 0.5
_PORT_FLAG = re.compile(r"^(--[\w-]*port|-p)$")
_PORT_FLAG_EQ = re.compile(r"^(--[\w-]*port)=(\d+)$")
# Default listening ports a program opens with no flag in the command: {program words: {port: flag}}.
IMPLICIT_PORTS: dict[tuple[str, ...], dict[int, str]] = {
    ("ray", "start", "--head"): {10001: "--ray-client-server-port", 52365: "--dashboard-agent-listen-port"},
}
# No dashboard (it needs ray[default], which is not installed) and a small object store. (No loopback node
# IP: Ray replaces 127.0.0.1 by the machine's address; its servers bind all interfaces, as in a container.)
EMULATION_FLAGS: dict[tuple[str, ...], tuple[str, ...]] = {
    ("ray", "start", "--head"): (
        "--include-dashboard=false",
        "--object-store-memory=100000000",
    ),
}


@dataclass(frozen=True)
class Image:
    """What deploy/Dockerfile gives a container: WORKDIR, ENV and the executables COPY'd to /usr/local/bin."""

    workdir: str
    env: dict[str, str]
    executables: dict[str, Path]


def read_image(dockerfile: Path) -> Image:
    """Returns the Image described by `dockerfile` (instructions joined across `\\` continuations)."""
    text = re.sub(r"\\\n", " ", dockerfile.read_text(encoding="utf-8"))
    workdir, env, exes = "/", dict[str, str](), dict[str, Path]()
    for line in text.splitlines():
        if not re.match(r"\s*(WORKDIR|ENV|COPY)\s", line, re.IGNORECASE):
            continue  # RUN lines need not be shell-splittable
        op, *args = shlex.split(line)
        if op.upper() == "WORKDIR":
            workdir = args[0]
        elif op.upper() == "ENV":
            env.update(tuple(a.split("=", 1)) for a in args if "=" in a)  # type: ignore[misc]
        elif op.upper() == "COPY" and len(args) == 2 and args[1].startswith("/usr/local/bin/"):
            exes[Path(args[1]).name] = REPO / args[0]
    return Image(workdir, env, exes)


def free_ports(count: int) -> list[int]:
    """Returns `count` distinct TCP ports that were free on 127.0.0.1 (all held open while choosing)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(count)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


def parse_duration(text: str | None, default: float) -> float:
    """Returns seconds for a compose duration such as '10s', '1m30s' or '500ms' (`default` when None)."""
    if not text:
        return default
    units = {"h": 3600.0, "m": 60.0, "s": 1.0, "ms": 1e-3, "us": 1e-6}
    parts = re.findall(r"(\d+(?:\.\d+)?)(ms|us|h|m|s)", str(text))
    if not parts:
        raise ValueError(f"not a compose duration: {text!r}")
    return sum(float(n) * units[u] for n, u in parts)


def _implicit(argv: list[str]) -> tuple[tuple[str, ...], ...]:
    return tuple(k for k in IMPLICIT_PORTS.keys() | EMULATION_FLAGS.keys() if all(w in argv for w in k))


def _strings(obj: Any) -> Iterator[str]:
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, Mapping):
        for value in obj.values():
            yield from _strings(value)
    elif isinstance(obj, list):
        for item in obj:
            yield from _strings(item)


def plan_ports(services: Mapping[str, Mapping[str, Any]]) -> dict[tuple[str, int], int]:
    """Returns {(service, container port): free local port} for every port some service listens on."""
    host_ref = re.compile(rf"(?<![\w.-])({'|'.join(map(re.escape, services))}):(\d+)")
    wanted: set[tuple[str, int]] = set()
    for name, svc in services.items():
        for port in svc.get("ports", []):
            target = port["target"] if isinstance(port, Mapping) else str(port).rsplit(":", 1)[-1]
            wanted.add((name, int(str(target).split("/")[0])))
        argv = list(svc["command"])
        for i, arg in enumerate(argv):
            eq = _PORT_FLAG_EQ.match(arg)
            if eq:
                wanted.add((name, int(eq[2])))
            elif _PORT_FLAG.match(arg) and i + 1 < len(argv) and argv[i + 1].isdigit():
                wanted.add((name, int(argv[i + 1])))
        for key in _implicit(argv):
            wanted.update((name, p) for p in IMPLICIT_PORTS.get(key, {}))
        for text in _strings([svc["command"], svc.get("healthcheck", {}), svc.get("environment", {})]):
            wanted.update((m[1], int(m[2])) for m in host_ref.finditer(text))
        for text in _strings(svc.get("healthcheck", {})):  # a probe of the container's own loopback
            wanted.update((name, int(p)) for p in re.findall(r"(?:127\.0\.0\.1|localhost):(\d+)", text))
    ordered = sorted(wanted)
    return dict(zip(ordered, free_ports(len(ordered)), strict=True))


class ComposeEmulator:
    """The services of one interpolated compose document, run as local processes under `workdir`."""

    def __init__(self, doc: Mapping[str, Any], workdir: Path, profiles: tuple[str, ...] = ()) -> None:
        self.services = {
            name: svc
            for name, svc in doc["services"].items()
            if not svc.get("profiles") or set(svc["profiles"]) & set(profiles)
        }
        self.workdir = workdir
        self.image = read_image(REPO / "deploy" / "Dockerfile")
        self.ports = plan_ports(self.services)
        hosts = [*map(re.escape, self.services), r"127\.0\.0\.1", "localhost", r"0\.0\.0\.0"]
        self._host_port = re.compile(rf"(?<![\w.-])({'|'.join(hosts)}):(\d+)")
        # Short and outside pytest's deep tmp path: Ray's AF_UNIX socket paths must stay under 108 bytes.
        self.ray_tmp = tempfile.mkdtemp(prefix="cemu-ray-", dir="/tmp")
        self.procs: list[Proc] = []
        self.healthy: set[str] = set()
        for sub in ("logs", "home", "volumes"):
            (workdir / sub).mkdir(parents=True, exist_ok=True)

    @classmethod
    def from_env(
        cls, env: Mapping[str, str], workdir: Path, profiles: tuple[str, ...] = ()
    ) -> ComposeEmulator:
        """Returns an emulator of docker-compose.yml interpolated from `env` (e.g. deploy_support.example_env)."""
        return cls(deploy_support.load_stack(env=env), workdir, profiles)

    def address(self, service: str, port: int) -> str:
        """Returns the local `127.0.0.1:PORT` standing for `service:port` (and for its published port)."""
        return f"127.0.0.1:{self.ports[(service, port)]}"

    def _mounts(self, service: str) -> list[tuple[str, str]]:
        mounts = []
        for vol in self.services[service].get("volumes", []):
            if isinstance(vol, str):
                source, target = vol.split(":")[:2]
                kind = "bind" if source.startswith((".", "/")) else "volume"
            else:
                source, target, kind = str(vol["source"]), str(vol["target"]), str(vol["type"])
            local = (REPO / source).resolve() if kind == "bind" else self.workdir / "volumes" / source
            local.mkdir(parents=True, exist_ok=True)
            mounts.append((target, str(local)))
        return mounts

    def rewrite(self, text: str, owner: str) -> str:
        """Returns `text` with `service:port` -> 127.0.0.1:FREE, the owner's own `127.0.0.1:port` (and
        localhost / 0.0.0.0) likewise, and mount targets replaced by their local folders."""

        def local(m: re.Match[str]) -> str:  # one pass, so a rewritten port is never rewritten again
            if m[1] in self.services:
                return self.address(m[1], int(m[2]))
            key = (owner, int(m[2]))  # a loopback / any address inside the owner's own container
            return f"{m[1]}:{self.ports[key]}" if key in self.ports else m[0]

        text = self._host_port.sub(local, text)
        for target, folder in self._mounts(owner):
            text = re.sub(rf"(?<![\w.-]){re.escape(target)}(?=/|$)", folder.replace("\\", "\\\\"), text)
        return text

    def argv_for(self, service: str, argv: list[str]) -> list[str]:
        """Returns the local argv of a container argv of `service`: rewritten, port flags remapped,
        implicit-port and emulation flags added, the program resolved on the emulated PATH."""
        out = [self.rewrite(a, service) for a in argv]
        for i, arg in enumerate(out):
            eq = _PORT_FLAG_EQ.match(arg)
            if eq and (service, int(eq[2])) in self.ports:
                out[i] = f"{eq[1]}={self.ports[(service, int(eq[2]))]}"
            elif _PORT_FLAG.match(arg) and i + 1 < len(out) and out[i + 1].isdigit():
                out[i + 1] = str(self.ports.get((service, int(out[i + 1])), out[i + 1]))
        for key in _implicit(argv):
            out += [f"{flag}={self.ports[(service, p)]}" for p, flag in IMPLICIT_PORTS.get(key, {}).items()]
            out += EMULATION_FLAGS.get(key, ())
            if key[:2] == ("ray", "start"):
                out.append(f"--temp-dir={self.ray_tmp}")
        return self._program(out[0]) + out[1:]

    def _program(self, name: str) -> list[str]:
        if name in self.image.executables:
            return [sys.executable, str(self.image.executables[name])]
        found = shutil.which(name, path=self.env_for(None)["PATH"])
        if found is None:
            raise FileNotFoundError(f"{name}: not found on the emulated image PATH")
        return [found]

    def env_for(self, service: str | None) -> dict[str, str]:
        """Returns the environment of a `service` container (None: the image's alone): this machine's
        minus PHYSHSI_*/RAY_* settings, then the image ENV, then the service's rewritten `environment`."""
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PHYSHSI_", "RAY_"))}
        for key, value in self.image.env.items():
            value = value.replace(self.image.workdir, str(REPO))
            env[key] = re.sub(r"\$\{(\w+)\}|\$(\w+)", lambda m: env.get(m[1] or m[2], ""), value)
        env["HOME"] = str(self.workdir / "home")  # the image's user home: fresh and empty
        raw = self.services[service].get("environment", {}) if service else {}
        pairs = raw.items() if isinstance(raw, Mapping) else (str(e).split("=", 1) for e in raw)
        env.update({str(k): self.rewrite(str(v), str(service)) for k, v in pairs})
        return env

    def start(self, service: str) -> Proc:
        """Starts one more process of `service` (own session, log under workdir/logs) and returns it."""
        index = 1 + sum(p.service == service for p in self.procs)
        log = self.workdir / "logs" / f"{service}-{index}.log"
        argv = self.argv_for(service, list(self.services[service]["command"]))
        with log.open("wb") as fh:
            popen = subprocess.Popen(argv, cwd=REPO, env=self.env_for(service), stdin=subprocess.DEVNULL,
                                     stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
        proc = Proc(service, argv, popen, log)
        self.procs.append(proc)
        return proc

    def probe(self, service: str) -> bool:
        """Runs `service`'s healthcheck test once, locally rewritten; returns whether it passed."""
        hc = self.services[service].get("healthcheck") or {}
        test = hc.get("test")
        if not test or hc.get("disable") or test[0] == "NONE":
            raise ValueError(f"{service}: no healthcheck to wait for")
        test = ["CMD-SHELL", test] if isinstance(test, str) else list(test)
        if test[0] == "CMD":
            argv = self.argv_for(service, test[1:])
        elif test[0] == "CMD-SHELL":
            argv = ["/bin/sh", "-c", self.rewrite(" ".join(test[1:]), service)]
        else:
            raise ValueError(f"{service}: healthcheck.test must start with CMD or CMD-SHELL, got {test[0]!r}")
        try:
            res = subprocess.run(argv, cwd=REPO, env=self.env_for(service), capture_output=True,
                                 timeout=parse_duration(hc.get("timeout"), 30.0), check=False)  # fmt: skip
        except subprocess.TimeoutExpired:
            return False
        return res.returncode == 0

    def _depends(self, service: str) -> dict[str, str]:
        deps = self.services[service].get("depends_on", {})
        if isinstance(deps, list):
            return {d: "service_started" for d in deps}
        return {d: str(spec.get("condition", "service_started")) for d, spec in deps.items()}

    def _ready(self, service: str, started: set[str]) -> bool:
        for dep, cond in self._depends(service).items():
            if dep not in self.services:
                raise ValueError(f"{service} depends on {dep}, which is not in the active profiles")
            done = [p.popen.poll() for p in self.procs if p.service == dep]
            met = {"service_started": dep in started, "service_healthy": dep in self.healthy,
                   "service_completed_successfully": bool(done) and all(rc == 0 for rc in done)}  # fmt: skip
            if not met[cond]:
                return False
        return True

    def up(self, timeout: float) -> None:
        """Starts every service in `depends_on` order (independent ones together) and returns once each
        is running and every service with a healthcheck passed it; RuntimeError/TimeoutError otherwise.
        Probes run in threads, so a slow one (`ray health-check` imports Ray) delays no other service."""
        order = list(graphlib.TopologicalSorter({n: self._depends(n) for n in self.services}).static_order())
        pending, started = [n for n in order if n in self.services], set[str]()
        checked = {n for n in self.services if (self.services[n].get("healthcheck") or {}).get("test")}
        deadline = time.monotonic() + timeout
        probes: dict[str, Future[bool]] = {}
        with ThreadPoolExecutor(max_workers=max(1, len(checked))) as pool:
            while True:
                self.check_running()
                for name in [n for n in pending if self._ready(n, started)]:
                    self.start(name)
                    pending.remove(name)
                    started.add(name)
                for name in (started & checked) - self.healthy:
                    if name not in probes:
                        probes[name] = pool.submit(self.probe, name)
                    elif probes[name].done() and probes.pop(name).result():
                        self.healthy.add(name)
                self.record_descendants()
                if not pending and checked & started <= self.healthy:
                    return
                if time.monotonic() > deadline:
                    raise TimeoutError(f"compose up: not healthy after {timeout:.0f} s: "
                                       f"{sorted((checked & started) - self.healthy)}, not started: {pending}\n"
                                       f"{self.tails()}")  # fmt: skip
                time.sleep(POLL_S)

    def scale(self, service: str, replicas: int) -> None:
        """Starts processes of `service` until `replicas` of them run (`docker compose up --scale`)."""
        while sum(p.service == service and p.popen.poll() is None for p in self.procs) < replicas:
            self.start(service)

    def check_running(self) -> None:
        """Raises RuntimeError naming the service (with its log tail) when a started process has exited."""
        for proc in self.procs:
            rc = proc.popen.poll()
            if rc is not None:
                raise RuntimeError(f"{proc.service} exited with status {rc}\n{self.tails([proc])}")

    def tails(self, procs: list[Proc] | None = None, lines: int = 25) -> str:
        """Returns the last `lines` lines of each process log, headed by the service name and argv."""
        out = []
        for proc in self.procs if procs is None else procs:
            text = proc.log.read_text(errors="replace").splitlines()[-lines:] if proc.log.exists() else []
            out.append(f"--- {proc.service} ({shlex.join(proc.argv)}):\n" + "\n".join(text))
        return "\n".join(out)

    def record_descendants(self) -> None:
        """Records every live descendant of each started process (see compose_procs.Proc.record)."""
        table = proc_table()
        for proc in self.procs:
            proc.record(table)

    def _dependants(self, service: str) -> set[str]:
        return {n for n in self.services if service in self._depends(n)}

    def down(self, grace: float = 10.0) -> list[str]:
        """Stops every started process as `docker compose down` does: dependants first, each wave at once
        (SIGTERM to the group, SIGKILL after its stop_grace_period, default `grace` s); returns
        'service: pid N' for each recorded process still alive afterwards ([] = nothing left over)."""
        self.record_descendants()
        left = list(self.procs)
        while left:
            wave = [p for p in left if not self._dependants(p.service) & {q.service for q in left}]
            wave = wave or left  # a dependency cycle cannot start, but never loop on one
            limits = {p.popen.pid: parse_duration(self.services[p.service].get("stop_grace_period"), grace)
                      for p in wave}  # fmt: skip
            stop_all(wave, limits)
            left = [p for p in left if p not in wave]
        time.sleep(0.2)
        table = proc_table()
        shutil.rmtree(self.ray_tmp, ignore_errors=True)
        return [f"{p.service}: pid {pid}" for p in self.procs for pid in p.running(table)]

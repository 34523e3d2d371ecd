"""`docker compose up` without a Docker engine: docker-compose.yml's default profile run as local processes.

The exact container argv of every service (interpolated from deploy/.env.example plus a test token) runs
through tests/support/compose_emulator.py: free loopback ports, health-gated start order, the compose
health checks run locally. Checked: the stack trains (the learner's /status counts samples and updates),
weights reach Redis, `physhsi status --json` answers, and one more `actor` process (`--scale actor=2`)
shows up as a second actor in /status. Everything started is stopped in a finally, leftovers asserted.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import redis

from tests.support import deploy_support
from tests.support.compose_emulator import REPO, ComposeEmulator

pytestmark = [pytest.mark.slow, pytest.mark.redis, pytest.mark.timeout(240)]

TOTAL_S = 180.0  # the whole scenario, from `up` to the second actor's samples


def _env() -> dict[str, str]:
    # The env file is the only knob `docker compose` has here: fewer envs per actor and one head CPU.
    return dict(deploy_support.example_env(PHYSHSI_ENVS_PER_ACTOR="2", RAY_HEAD_NUM_CPUS="1"))


def _status(address: str, token: str | None) -> dict[str, Any]:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    req = urllib.request.Request(f"http://{address}/status", headers=headers)
    with urllib.request.urlopen(req, timeout=10) as resp:
        return dict(json.loads(resp.read()))


def _wait(emu: ComposeEmulator, what: str, deadline: float, probe: Callable[[], Any]) -> Any:
    """Returns the first truthy probe() result, polling until `deadline`; fails with the stack's logs."""
    while True:
        emu.check_running()
        result = probe()
        if result:
            return result
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}\n{emu.tails()}")
        time.sleep(1.0)


def test_rewritten_commands_reach_only_local_ports(tmp_path: Path) -> None:
    emu = ComposeEmulator.from_env(_env(), tmp_path)
    try:
        assert set(emu.services) == {"redis", "learner", "ray-head", "actor"}  # the default profile
        ports = set(emu.ports.values())
        assert len(ports) == len(emu.ports), "two container ports share one local port"
        for name, svc in emu.services.items():
            argv = emu.argv_for(name, list(svc["command"]))
            text = " ".join(argv)
            survivors = [h for h in emu.services if re.search(rf"(?<![\w.-]){re.escape(h)}:\d", text)]
            assert not survivors, f"{name}: host names {survivors} survived: {text}"
            assert not [a for a in argv if a.startswith(("/configs", "/runs"))], (
                f"{name}: unmapped mount: {text}"
            )
            assert Path(argv[0]).is_file(), argv[0]
        learner = emu.argv_for("learner", list(emu.services["learner"]["command"]))
        assert learner[learner.index("--grpc-port") + 1] == str(emu.ports[("learner", 50051)])
        actor = emu.argv_for("actor", list(emu.services["actor"]["command"]))
        assert actor[actor.index("--learner") + 1] == emu.address("learner", 50051)
        assert not emu.probe("redis") and not emu.probe("learner"), (
            "a health check passed with nothing running"
        )
    finally:
        shutil.rmtree(emu.ray_tmp, ignore_errors=True)


def test_opt_in_profiles_reach_the_ray_head_on_its_remapped_ports(tmp_path: Path) -> None:
    emu = ComposeEmulator.from_env(_env(), tmp_path, profiles=("train", "ray-workers"))
    try:
        head = emu.argv_for("ray-head", list(emu.services["ray-head"]["command"]))
        client_port = emu.ports[("ray-head", 10001)]  # Ray's default client port, named only by the trainer
        assert f"--ray-client-server-port={client_port}" in head and f"--temp-dir={emu.ray_tmp}" in head
        trainer = emu.argv_for("trainer", list(emu.services["trainer"]["command"]))
        assert trainer[trainer.index("--ray-address") + 1] == f"ray://127.0.0.1:{client_port}"
        worker = emu.argv_for("ray-worker", list(emu.services["ray-worker"]["command"]))
        assert f"--address={emu.address('ray-head', 6380)}" in worker
        assert f"--port={emu.ports[('ray-head', 6380)]}" in head
    finally:
        shutil.rmtree(emu.ray_tmp, ignore_errors=True)


def test_compose_stack_trains_and_scales(tmp_path: Path) -> None:
    if shutil.which("redis-server") is None or shutil.which("redis-cli") is None:
        pytest.skip("redis-server / redis-cli not installed")
    env = _env()
    token = env["PHYSHSI_TOKEN"]
    emu = ComposeEmulator.from_env(env, tmp_path)
    deadline = time.monotonic() + TOTAL_S
    status_addr = emu.address("learner", 8080)
    try:
        emu.up(timeout=TOTAL_S - 30)
        assert emu.healthy == {"redis", "learner", "ray-head"}

        def trained() -> dict[str, Any] | None:
            doc = _status(status_addr, token)
            return doc if doc["samples"]["received"] > 0 and doc["updates"] >= 1 else None

        doc = _wait(emu, "samples and one update in /status", deadline, trained)
        assert [a["envs"] for a in doc["actors"]] == [2]  # PHYSHSI_ENVS_PER_ACTOR reached the actor
        with pytest.raises(urllib.error.HTTPError) as refused:  # the token from the env file is enforced
            _status(status_addr, None)
        assert refused.value.code == 401
        weights = redis.Redis.from_url(f"redis://{emu.address('redis', 6379)}/0", socket_timeout=5)
        try:
            assert int(weights.get("physhsi:weights:version") or 0) >= 1, "no weights published to Redis"
        finally:
            weights.close()

        cli = subprocess.run([str(REPO / ".venv/bin/physhsi"), "status", "--learner", status_addr, "--json"],
                             env=emu.env_for("actor"), capture_output=True, text=True, timeout=60, check=False)  # fmt: skip
        assert cli.returncode == 0, cli.stderr
        assert json.loads(cli.stdout)["updates"] >= 1

        emu.scale("actor", 2)  # what `docker compose up --scale actor=2` adds: the same command once more

        def two_actors() -> bool:
            rows = _status(status_addr, token)["actors"]
            return len(rows) == 2 and all(r["samples_accepted"] > 0 for r in rows)

        _wait(emu, "a second actor sending samples", deadline, two_actors)
    finally:
        leftovers = emu.down()
    assert not leftovers, f"processes still running after down: {leftovers}"

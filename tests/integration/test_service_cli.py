"""`physhsi learner` as a real subprocess: parseable ports line, serving, clean SIGINT shutdown, bind refusal."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

from learner.service.client import LearnerClient
from learner.service.synthetic import synthetic_fragment

OBS, AMP = 10, 16
LINE = re.compile(r"learner listening grpc=(\S+):(\d+) status=(\S+):(\d+)")


def _cmd(repo_root: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "physhsi.cli.main", "learner", "--config", str(repo_root / "configs/smoke.yaml"),
            "--core", "sink", "--obs-dim", str(OBS), "--amp-dim", str(AMP), "--grpc-port", "0", "--status-port", "0",
            *extra]  # fmt: skip


def test_learner_command_serves_and_stops(repo_root: Path, tmp_path: Path) -> None:
    env = {**os.environ, "PHYSHSI_TOKEN": "tok"}
    proc = subprocess.Popen(_cmd(repo_root, "--run-dir", str(tmp_path)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=repo_root)  # fmt: skip
    try:
        assert proc.stdout is not None
        match = LINE.match(proc.stdout.readline().strip())
        assert match, "first stdout line must announce the ports"
        grpc_addr, http_addr = f"{match[1]}:{match[2]}", f"{match[3]}:{match[4]}"
        assert match[1] == "127.0.0.1"
        client = LearnerClient(grpc_addr, token="tok")  # token from $PHYSHSI_TOKEN is enforced
        reply = client.register("a0", "h", 2, "i0")
        assert (reply.obs_dim, reply.amp_dim, reply.max_unacked) == (OBS, AMP, 2)
        stream = client.fragment_stream(max_unacked=reply.max_unacked)
        for seq in range(20):  # smoke batch_samples = 128 = 8 fragments of 8 x 2
            stream.send(synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                                           steps=8, envs=2, obs_dim=OBS, amp_dim=AMP), timeout=10)  # fmt: skip
        assert stream.flush(timeout=20)
        stream.close()
        client.close()
        req = urllib.request.Request(f"http://{http_addr}/status", headers={"Authorization": "Bearer tok"})
        deadline = time.monotonic() + 10
        while True:
            with urllib.request.urlopen(req, timeout=5) as resp:
                doc = json.loads(resp.read())
            if doc["weight_version"] >= 2 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        assert doc["weight_version"] == 2 and doc["samples"]["accepted"] == 20 * 16
        status_cli = subprocess.run([str(Path(sys.executable).parent / "physhsi"), "status", "--learner", http_addr,
                                     "--token", "tok"], capture_output=True, text=True, timeout=30)  # fmt: skip
        assert status_cli.returncode == 0, status_cli.stderr
        assert "weight version 2" in status_cli.stdout and "episodes finished" in status_cli.stdout
        assert any(line.startswith("a0 ") for line in status_cli.stdout.splitlines())  # the actor's row
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "learner stopped" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_non_loopback_bind_without_token_is_refused(repo_root: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PHYSHSI_TOKEN"}
    res = subprocess.run(_cmd(repo_root, "--bind", "0.0.0.0"), capture_output=True, text=True, env=env,
                         cwd=repo_root, timeout=60)  # fmt: skip
    assert res.returncode == 2
    assert "service.bind" in res.stderr and "token" in res.stderr

"""`physhsi learner` as a real subprocess: parseable ports line, serving, clean SIGINT shutdown, bind refusal,
and its own periodic evaluation + policy preview (`--eval-every`)."""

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
import pytest

from learner.service.core_factory import resolve_dims
from learner.service.synthetic import synthetic_fragment
from physhsi.config import load_config
from tests.support.train_support import wait_for
from transport.client import LearnerClient

OBS, AMP = 10, 16
LINE = re.compile(r"learner listening grpc=(\S+):(\d+) status=(\S+):(\d+)")


def _cmd(repo_root: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "launch.cli.main", "learner", "--config", str(repo_root / "configs/smoke.yaml"),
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


def _send_fragments(address: str, obs_dim: int, amp_dim: int, count: int) -> None:
    """Streams `count` synthetic fragments of 8 steps x 2 envs (smoke: 8 per update) as one actor."""
    client = LearnerClient(address, token="tok")
    reply = client.register("a0", "h", 2, "i0")
    stream = client.fragment_stream(max_unacked=reply.max_unacked)
    for seq in range(count):
        stream.send(synthetic_fragment(np.random.default_rng(seq), actor_id="a0", incarnation="i0", seq=seq,
                                       steps=8, envs=2, obs_dim=obs_dim, amp_dim=amp_dim), timeout=30)  # fmt: skip
    assert stream.flush(timeout=60)
    stream.close()
    client.close()


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_learner_command_runs_the_periodic_eval_and_its_preview(repo_root: Path, tmp_path: Path) -> None:
    """The cluster case: `physhsi learner --eval-every` (what docker compose runs) evaluates its own
    checkpoints in a thread and serves the preview on its status port, with no `physhsi train` around."""
    obs_dim, amp_dim = resolve_dims(load_config(repo_root / "configs/smoke.yaml"))
    cmd = [sys.executable, "-m", "launch.cli.main", "learner", "--config", str(repo_root / "configs/smoke.yaml"),
           "--grpc-port", "0", "--status-port", "0", "--run-dir", str(tmp_path), "--eval-every", "1s",
           "--eval-trials", "2"]  # fmt: skip
    env = {**os.environ, "PHYSHSI_TOKEN": "tok", "MUJOCO_GL": "osmesa"}
    with (tmp_path / "learner.err").open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=env, cwd=repo_root)
    assert proc.stdout is not None
    try:
        match = LINE.match(proc.stdout.readline().strip())
        assert match, (tmp_path / "learner.err").read_text()[-2000:]
        assert proc.stdout.readline().startswith("periodic eval every 1 s: 2 trials and a policy preview")
        _send_fragments(f"{match[1]}:{match[2]}", obs_dim, amp_dim, 20)  # 2 updates: a checkpoint
        base = f"http://{match[3]}:{match[4]}"

        def listed() -> list[dict]:
            req = urllib.request.Request(f"{base}/previews", headers={"Authorization": "Bearer tok"})
            with urllib.request.urlopen(req, timeout=10) as resp:
                return list(json.loads(resp.read())["previews"])

        [preview, *_] = wait_for(listed, 400, "a preview from the learner's own periodic eval")
        assert preview["weight_version"] >= 2 and preview["checkpoint"].startswith("ckpt_")
        assert (tmp_path / "previews" / "000000.webp").is_file()
        req = urllib.request.Request(f"{base}/status", headers={"Authorization": "Bearer tok"})
        with urllib.request.urlopen(req, timeout=10) as resp:
            assert json.loads(resp.read())["eval"]["success_rate"] is not None  # the dashboard's eval chart
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=180)
        assert proc.returncode == 0 and "[eval] ckpt_" in out and "learner stopped" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_eval_every_is_refused_with_the_sink_core(repo_root: Path) -> None:
    res = subprocess.run(_cmd(repo_root, "--eval-every", "1m"), capture_output=True, text=True, cwd=repo_root,
                         timeout=60)  # fmt: skip
    assert res.returncode == 2 and "--eval-every" in res.stderr and "sink" in res.stderr

"""The live dashboard at GET / on the status port, end to end in headless Chromium.

A real learner (the smoke-config PPO + AMP core) trains from a real rollout actor (MuJoCo envs, gRPC stream)
with a shared token; the page is opened as `/?token=...`, and the DOM Chromium dumps after the page's
scripts ran shows the chart point counts and the actor table. A screenshot is kept as artifacts/dashboard.png.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from actors.worker import WorkerOptions, run_worker
from learner.service.core_factory import learner_core, resolve_dims
from learner.service.server import LearnerService, ServiceOptions
from learner.service.sink_learner import SinkCore
from learner.service.synthetic import mlp_arrays
from physhsi.config import load_config
from tests.support.browser import browse, http_get
from tests.support.service_options import service_options

TOKEN = "dash-board-token"
FRAGMENTS = 28  # smoke config: 8 steps x 2 envs per fragment, 128 samples per update -> 3 updates


class _Dom(HTMLParser):
    """Collects what the page wrote into the DOM: body and canvas attributes, actor-table rows."""

    def __init__(self) -> None:
        super().__init__()
        self.body: dict[str, str] = {}
        self.canvases: dict[str, dict[str, str]] = {}
        self.rows: list[list[str]] = []
        self._in_tbody = False
        self._in_cell = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag == "body":
            self.body = a
        elif tag == "canvas":
            self.canvases[a["id"]] = a
        elif tag == "tbody":
            self._in_tbody = True
        elif tag == "tr" and self._in_tbody:
            self.rows.append([])
        elif tag == "td" and self._in_tbody:
            self._in_cell = True
            self.rows[-1].append("")

    def handle_endtag(self, tag: str) -> None:
        if tag == "tbody":
            self._in_tbody = False
        elif tag == "td":
            self._in_cell = False

    def handle_data(self, data: str) -> None:
        if self._in_cell:
            self.rows[-1][-1] += data


@pytest.fixture
def trained(repo_root: Path, tmp_path: Path) -> Iterator[LearnerService]:
    sets = [f"learner.run_dir={tmp_path / 'run'}", f"service.token={TOKEN}",
            "service.max_fragments_per_second_per_actor=0"]  # fmt: skip
    cfg = load_config(repo_root / "configs" / "smoke.yaml", sets)
    obs_dim, amp_dim = resolve_dims(cfg)
    core, checkpointer = learner_core(cfg, obs_dim, amp_dim, resume=False)
    opts = ServiceOptions.from_config(cfg, obs_dim, amp_dim)
    service = LearnerService(core, opts, checkpointer).start()
    stop = threading.Event()
    worker_opts = WorkerOptions(learner=service.grpc_address, token=TOKEN, max_fragments=FRAGMENTS)
    worker = threading.Thread(target=run_worker, args=(cfg, worker_opts, "actor-0", stop, "inc-dash"))
    worker.start()
    try:
        worker.join(timeout=240)
        assert not worker.is_alive(), "the actor did not finish its fragments"
        deadline = time.monotonic() + 60
        while service.status()["updates"] < 3 or service.status()["queue"]["depth"] > 0:
            assert time.monotonic() < deadline and service.loop.error is None
            time.sleep(0.1)
        service.tracker.eval_result(0.25, 8)  # what the driver reports after an evaluation
        yield service
    finally:
        stop.set()
        worker.join(timeout=30)
        service.stop(final_checkpoint=False)


@pytest.mark.slow
def test_dashboard_shows_live_training(trained: LearnerService, repo_root: Path, tmp_path: Path) -> None:
    base = f"http://{trained.status_address}"
    code, _, body = http_get(f"{base}/history", TOKEN)
    history = json.loads(body)
    assert code == 200 and history and history[-1]["eval"]["success_rate"] == 0.25
    artifacts = repo_root / "artifacts"
    artifacts.mkdir(exist_ok=True)
    dom = _Dom()
    dom.feed(browse(f"{base}/?token={TOKEN}", tmp_path / "profile", "--dump-dom"))
    status = trained.status()
    assert int(dom.body["data-ticks"]) >= 1 and int(dom.body["data-history-points"]) >= len(history)
    assert int(dom.body["data-weight-version"]) == status["weight_version"] >= 3
    points = {
        cid: dict(item.split(":") for item in c["data-series-points"].split(","))
        for cid, c in dom.canvases.items()
    }
    # every training series holds points (history + live ticks); episodes finished by timeout at least
    for cid in ("chart-rewards", "chart-disc", "chart-throughput"):
        assert all(int(n) >= 2 for n in points[cid].values()), (cid, points[cid])
    assert status["episodes"]["finished"] > 0 and int(points["chart-success"]["success_rate"]) >= 1
    assert int(points["chart-success"]["eval_success"]) >= 1
    # the learner's diagnostics, under their Learner.update names (every update reports them)
    for cid in ("chart-logits", "chart-ppo", "chart-value", "chart-lr", "chart-std"):
        assert all(int(n) >= 1 for n in points[cid].values()), (cid, points[cid])
    assert [row[:3] for row in dom.rows] == [["actor-0", status["actors"][0]["host"], "2"]]
    assert dom.rows[0][3] == "inc-dash"
    shot = artifacts / "dashboard.png"
    shot.unlink(missing_ok=True)
    browse(f"{base}/?token={TOKEN}", tmp_path / "profile2", f"--screenshot={shot}", "--window-size=1280,900")
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000


def test_page_is_open_but_data_needs_the_token(tmp_path: Path) -> None:
    core = SinkCore(mlp_arrays(np.random.default_rng(0), 6, (4,), 28), 1 << 30)
    service = LearnerService(core, service_options(6, 8, {"service.token": TOKEN})).start()
    base = f"http://{service.status_address}"
    try:
        code, headers, page = http_get(f"{base}/")
        assert code == 200 and headers["Content-Type"].startswith("text/html") and b"<canvas" in page
        assert "connect-src 'self'" in headers["Content-Security-Policy"]
        assert headers["Referrer-Policy"] == "no-referrer"  # the ?token= must not leak in a Referer
        assert b"<script src" not in page and b"http://" not in page and b"https://" not in page
        assert http_get(f"{base}/healthz")[0] == 200
        for route in ("/status", "/history", "/metrics"):
            assert http_get(base + route)[0] == 401 and http_get(base + route, "wrong")[0] == 401
            assert http_get(base + route, TOKEN)[0] == 200
        service.tracker.record_history(min_interval_s=0.0)
        points = json.loads(http_get(f"{base}/history", TOKEN)[2])
        assert len(points) == 1 and points[0]["weight_version"] == 0 and points[0]["updates"] == 0
    finally:
        service.stop()

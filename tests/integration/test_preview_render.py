"""The policy preview end to end without training: the periodic evaluation renders the shipped sit policy
(real MuJoCo, offscreen), the preview store keeps it in the run dir, and the status server serves it with
the same token rule as /status."""

from __future__ import annotations

import dataclasses
import io
import json
import shutil
import socket
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image, ImageSequence

from launch.periodic_eval import PeriodicEval
from learner.service.previews import PreviewStore
from learner.service.status.http import StatusHTTPServer
from physhsi.evaluation.policy_io import load_policy

TOKEN = "pre-view-token"


def _get(url: str, token: str = "") -> tuple[int, str, bytes]:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=10) as resp:
            return int(resp.status), resp.headers["Content-Type"], resp.read()
    except urllib.error.HTTPError as exc:
        return int(exc.code), exc.headers["Content-Type"], exc.read()


def _raw_get(port: int, path: bytes) -> int:
    """Returns the status code of a GET of the raw bytes `path` (urllib would percent-encode them)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(b"GET " + path + f" HTTP/1.0\r\nAuthorization: Bearer {TOKEN}\r\n\r\n".encode())
        return int(sock.makefile("rb").readline().split()[1])


def test_periodic_eval_previews_the_checkpoint_and_the_server_serves_it(
    repo_root: Path, tmp_path: Path
) -> None:
    shipped = repo_root / "policies" / "sit.pt"
    loaded = load_policy(shipped)
    run_dir = tmp_path / "run"
    (run_dir / "checkpoints").mkdir(parents=True)
    shutil.copy(shipped, run_dir / "checkpoints" / "ckpt_00000007.pt")
    cfg = dataclasses.replace(
        loaded.cfg, learner=dataclasses.replace(loaded.cfg.learner, run_dir=str(run_dir))
    )
    store = PreviewStore(run_dir / "previews")
    reports: list[tuple[float, int]] = []
    evaluator = PeriodicEval(
        cfg, every_s=3600, trials=2, report=lambda r, n: reports.append((r, n)), seconds=1.0,
        preview=store.add,
    )  # fmt: skip
    assert evaluator.evaluate_once() is not None and len(reports) == 1
    assert evaluator.previews == 1
    [meta] = store.list()
    assert meta["weight_version"] == loaded.state.version > 0 and meta["checkpoint"] == "ckpt_00000007.pt"
    assert (meta["episodes"], meta["width"], meta["height"]) == (4, 320, 240)  # 2 x 2 tiles of 160 x 120
    assert meta["frames"] == 11 and meta["fps"] == 10.0  # 1 s (the eval's length) at 10 fps, first frame too
    assert 0 <= meta["successes"] + meta["falls"] <= 4
    assert (run_dir / "previews" / "000000.webp").is_file()

    server = StatusHTTPServer("127.0.0.1", 0, dict, lambda: (True, "ok"), TOKEN, previews=store).start()
    base = f"http://127.0.0.1:{server.port}"
    try:
        for route in ("/previews", "/previews/0"):
            assert _get(base + route)[0] == 401 and _get(base + route, "wrong")[0] == 401
        code, ctype, body = _get(f"{base}/previews", TOKEN)
        assert code == 200 and json.loads(body) == {"keep": 10, "previews": [meta]}
        code, ctype, clip = _get(f"{base}/previews/0", TOKEN)
        assert code == 200 and ctype == "image/webp"
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(io.BytesIO(clip)))]
        assert frames[0].shape == (240, 320, 3)
        for k in range(4):  # every tile shows a rendered scene (floor, character), not a flat colour
            r, c = divmod(k, 2)
            assert frames[0][r * 120 : (r + 1) * 120, c * 160 : (c + 1) * 160].std() > 10.0
        assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 1.0  # the character moved
        for bad in ("/previews/1", "/previews/abc", "/previews/-0", "/previews/0/../0", "/previews/%30"):
            assert _get(base + bad, TOKEN)[0] == 404, bad
        assert (
            _raw_get(server.port, b"/previews/\xb2") == 404
        )  # a Latin-1 superscript two: isdigit() says yes
    finally:
        server.stop()


def test_a_failing_preview_does_not_cost_the_evaluation(repo_root: Path, tmp_path: Path) -> None:
    shipped = repo_root / "policies" / "sit.pt"
    loaded = load_policy(shipped)
    (tmp_path / "checkpoints").mkdir()
    shutil.copy(shipped, tmp_path / "checkpoints" / "ckpt_00000001.pt")
    cfg = dataclasses.replace(
        loaded.cfg, learner=dataclasses.replace(loaded.cfg.learner, run_dir=str(tmp_path))
    )
    reports: list[tuple[float, int]] = []

    def broken(*_: object) -> None:
        raise OSError("disk full")

    evaluator = PeriodicEval(
        cfg, every_s=3600, trials=1, report=lambda r, n: reports.append((r, n)), seconds=0.5, preview=broken
    )
    assert evaluator.evaluate_once() is not None and len(reports) == 1 and evaluator.previews == 0

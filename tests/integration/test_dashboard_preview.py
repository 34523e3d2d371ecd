"""The dashboard's policy preview, end to end: `physhsi train --eval-every` on the smoke config (real Ray
actors, real learner), the periodic evaluation renders previews in the driver, and headless Chromium
shows one on the page: the screenshot's preview area holds a rendered scene, not a blank or broken image,
and the caption gives that preview's weight version and success / fall count. The screenshot is kept as
artifacts/dashboard_preview.png.
"""

from __future__ import annotations

import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from launch.driver import TrainOptions
from physhsi.config import load_config
from tests.support.browser import browse, http_get
from tests.support.train_support import TrainThread, ray_tmp, wait_for  # noqa: F401  (ray_tmp: a fixture)

pytestmark = [pytest.mark.ray, pytest.mark.slow]
TOKEN = "pre-view-dash-token"
WINDOW = "--window-size=1280,1000"


class _Preview(HTMLParser):
    """Collects the attributes of <body> and the preview <img>, and the caption's text, from a dumped DOM."""

    def __init__(self) -> None:
        super().__init__()
        self.body: dict[str, str] = {}
        self.img: dict[str, str] = {}
        self.caption = ""
        self._in_caption = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag == "body":
            self.body = a
        elif tag == "img" and a.get("id") == "preview-img":
            self.img = a
        self._in_caption = tag == "div" and a.get("id") == "preview-caption"

    def handle_endtag(self, tag: str) -> None:
        self._in_caption = False

    def handle_data(self, data: str) -> None:
        if self._in_caption:
            self.caption += data


def _dom(url: str, profile: Path) -> _Preview:
    dom = _Preview()
    dom.feed(browse(url, profile, "--dump-dom", WINDOW))
    return dom


def _check_caption(dom: _Preview, base: str) -> None:
    """The caption names the shown preview's weight version and its success / fall count (from /previews)."""
    listed = json.loads(http_get(f"{base}/previews", TOKEN)[2])["previews"]
    shown = next(p for p in listed if p["id"] == int(dom.img["data-preview-id"]))
    assert f"weight version {shown['weight_version']} " in dom.caption, dom.caption
    score = f"{shown['successes']}/{shown['episodes']} succeeded, {shown['falls']} fell"
    assert score in dom.caption, (dom.caption, shown)


@pytest.mark.usefixtures("ray_tmp")
def test_dashboard_shows_the_live_policy_preview(repo_root: Path, tmp_path: Path) -> None:
    if shutil.which("chromium") is None:
        pytest.skip("chromium is not installed (bash deploy/install-system-deps.sh)")
    run_dir = tmp_path / "run"
    cfg = load_config("configs/smoke.yaml", [f"learner.run_dir={run_dir}", f"service.token={TOKEN}"])
    opts = TrainOptions(progress_every_s=2.0, eval_every_s=1.0, eval_trials=2, eval_seconds=2.0)
    train = TrainThread(cfg, opts)
    try:
        wait_for(lambda: len(list((run_dir / "previews").glob("*.json"))) >= 2, 420, "two previews")
        base = "http://" + (run_dir / "status_address").read_text().strip()
        listed = json.loads(http_get(f"{base}/previews", TOKEN)[2])["previews"]
        assert len(listed) >= 2 and listed[0]["id"] > listed[1]["id"]
        assert listed[0]["weight_version"] > listed[1]["weight_version"] > 0
        dom = _dom(f"{base}/?token={TOKEN}", tmp_path / "p1")
        assert int(dom.body["data-preview-count"]) >= 2
        assert dom.img["data-loaded"] == "320x240"  # the browser decoded the 2 x 2 tiles of 160 x 120
        newest = int(dom.img["data-preview-id"])
        assert newest >= listed[0]["id"]
        _check_caption(dom, base)
        older = _dom(f"{base}/?token={TOKEN}&preview=1", tmp_path / "p2")  # one step back
        assert int(older.img["data-preview-id"]) < newest and older.img["data-loaded"] == "320x240"
        _check_caption(older, base)
        (repo_root / "artifacts").mkdir(exist_ok=True)
        shot = repo_root / "artifacts" / "dashboard_preview.png"
        shot.unlink(missing_ok=True)
        browse(f"{base}/?token={TOKEN}", tmp_path / "p3", f"--screenshot={shot}", WINDOW)
    finally:
        train.stop()
    left, top, width, height = (int(v) for v in dom.img["data-rect"].split(","))
    assert width >= 320 and height >= 240
    page = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    area = page[top : top + height, left : left + width]
    assert area.shape[:2] == (height, width), "the preview lies outside the screenshot"
    # a rendered scene (checkered floor, sky, character) varies strongly; a blank, white or broken image does not
    assert area.std() > 15.0, f"preview area looks blank (std {area.std():.1f}); see {shot}"
    assert (area.mean(axis=2) < 200).mean() > 0.5  # mostly not the white card behind it

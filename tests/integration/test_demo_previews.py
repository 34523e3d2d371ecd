"""`make demo`'s policy previews, scaled down: a bounded `physhsi train` run (the smoke config, real Ray
actors) with a periodic evaluation leaves several previews in RUN_DIR/previews/ once it has ended, so they
outlive the dashboard. The schedule itself (first at the first checkpoint, then every `--eval-every` from
start to start) is tests/unit/test_periodic_eval_schedule.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from launch.driver import TrainOptions, train
from physhsi.config import load_config
from tests.support.train_support import ray_tmp  # noqa: F401  (a fixture)

pytestmark = [pytest.mark.ray, pytest.mark.slow]


@pytest.mark.timeout(600)
@pytest.mark.usefixtures("ray_tmp")
def test_a_demo_style_run_leaves_its_previews_in_the_run_dir(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    cfg = load_config("configs/smoke.yaml", [f"learner.run_dir={run_dir}"])
    # demo.sh: --duration 3m --eval-every 30s; here a minute and a half, every 10 s
    opts = TrainOptions(
        duration_s=90.0, progress_every_s=10.0, eval_every_s=10.0, eval_trials=2, eval_seconds=2.0
    )
    result = train(cfg, opts)
    assert result.updates > 0 and result.last_checkpoint is not None
    clips = sorted((run_dir / "previews").glob("*.webp"))
    metas = [json.loads(p.read_text()) for p in sorted((run_dir / "previews").glob("*.json"))]
    assert len(clips) >= 2 and len(metas) == len(clips), [p.name for p in clips]
    assert all(c.stat().st_size > 1000 and c.read_bytes()[:4] == b"RIFF" for c in clips)
    versions = [m["weight_version"] for m in metas]
    assert versions == sorted(set(versions)) and versions[0] > 0  # one per new checkpoint, oldest first

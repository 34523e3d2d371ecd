"""`physhsi train` refuses a bad invocation before any side effect (no run-dir files, no Ray)."""

from __future__ import annotations

from pathlib import Path

import pytest

from launch.cli.main import main


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--set", "service.bind=0.0.0.0"], "service.bind: refusing to bind non-loopback address"),
        (["--actors", "-2"], "actors.num_actors = -2"),
        (["--actors", "65"], "actors.num_actors = 65 must be <= actors.max_actors = 64"),
        (["--redis-url", "redis://:REDACTED@r:6379/0"], "service.redis_url: its password was redacted"),
    ],
)
def test_train_refuses_before_side_effects(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str],
    fragment: str,
) -> None:
    monkeypatch.delenv("PHYSHSI_TOKEN", raising=False)
    run_dir = tmp_path / "run"
    argv = ["train", "--config", "configs/smoke.yaml", "--run-dir", str(run_dir), *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1
    assert not run_dir.exists()  # no config.yaml, no metrics.csv
    import sys

    ray = sys.modules.get("ray")
    assert ray is None or not ray.is_initialized()

"""`physhsi eval` and `physhsi render --checkpoint` end to end on a real (tiny, untrained) checkpoint."""

from __future__ import annotations

import json
import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from launch.cli.main import main
from tests.support.eval_support import TINY, make_checkpoint

KEYS = ("success_rate", "execution_time_s", "precision_m", "trials")


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ckpt")
    return {task: make_checkpoint(root / f"{task}.pt", task) for task in ("sit", "carry")}


def _eval_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    capsys.readouterr()
    assert main(["eval", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)  # --json prints only the JSON


def _check_summary(s: dict, trials: int, seconds: float) -> None:
    for key in KEYS:
        assert (key in s and f"{key}_ci95" in s) or key == "trials"
    assert s["trials"] == trials and 0 <= s["successes"] <= trials
    assert 0.0 <= s["success_rate"] <= 1.0
    lo, hi = s["success_rate_ci95"]
    eps = 1e-12  # the Wilson bounds carry float rounding (a 0 % rate can give lo = 5e-17)
    assert -eps <= lo <= s["success_rate"] + eps and s["success_rate"] - eps <= hi <= 1.0 + eps
    assert hi > lo  # Wilson: never a zero-width interval
    if s["successes"]:
        assert 0.0 < s["execution_time_s"] <= seconds and 0.0 <= s["precision_m"] <= 0.3
    else:
        assert s["execution_time_s"] is None and s["precision_m"] is None


def test_eval_json_in_process(ckpts: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--checkpoint", str(ckpts["sit"]), "--trials", "8", "--workers", "0", "--seconds", "2"]
    report = _eval_json(capsys, [*argv, *[a for t in TINY for a in ("--set", t)]])
    _check_summary(report, 8, 2.0)
    assert report["task"] == "sit" and report["objects"] == "test" and report["perturb"] == "none"
    assert report["checkpoint"] == str(ckpts["sit"]) and report["deterministic"] is True
    again = _eval_json(capsys, [*argv, *[a for t in TINY for a in ("--set", t)]])
    assert again == report  # deterministic actions + per-trial seeds: the same numbers


def test_eval_perturb_markdown_beside_paper(
    ckpts: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    argv = [
        "eval",
        "--checkpoint",
        str(ckpts["carry"]),
        "--trials",
        "4",
        "--workers",
        "0",
        "--seconds",
        "1.5",
    ]
    assert main([*argv, "--perturb"]) == 0
    out = capsys.readouterr().out
    assert "| physhsi (carry, perturbed) | 4 |" in out and "| paper Table 2 (carry) | 4096 | 89.4 |" in out
    assert "object moved" in out and out.count("| physhsi (carry, perturbed) |") == 2
    report = _eval_json(capsys, [*argv[1:], "--perturb"])
    assert report["perturb"] == "projectiles"
    _check_summary(report, 4, 1.5)
    _check_summary(report["object_moved"], 4, 1.5)


def test_eval_on_imported_objects(
    ckpts: dict[str, Path], shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mesh = shared_data / "meshes" / "furniture" / "aws_ChairA_01_collision_m.obj"
    objects = tmp_path / "objects"
    assert (
        main(["objects", "import", str(mesh), "--category", "chair", "--out", str(objects / "chairA")]) == 0
    )
    argv = ["--checkpoint", str(ckpts["sit"]), "--trials", "3", "--workers", "0", "--seconds", "1"]
    report = _eval_json(capsys, [*argv, "--objects", str(objects)])
    assert report["objects"] == str(objects)
    _check_summary(report, 3, 1.0)
    # A folder with no sit-category object is refused, naming the folder.
    assert main(["eval", *argv, "--objects", str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err


def test_eval_rejects_bad_input(
    ckpts: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "torn.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["eval", "--checkpoint", str(bad), "--workers", "0"]) == 2
    assert "torn.pt" in capsys.readouterr().err
    # A carry policy has a carry-sized observation: evaluating it on sit is refused.
    assert main(["eval", "--checkpoint", str(ckpts["carry"]), "--task", "sit", "--workers", "0"]) == 2
    assert "observations" in capsys.readouterr().err


@pytest.mark.ray
def test_eval_over_two_ray_workers(ckpts: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--checkpoint", str(ckpts["carry"]), "--trials", "6", "--seconds", "1", "--batch-size", "2"]
    ray_report = _eval_json(capsys, [*argv, "--workers", "2"])
    _check_summary(ray_report, 6, 1.0)
    local = _eval_json(capsys, [*argv, "--workers", "0"])
    assert ray_report["successes"] == local["successes"]  # same trials, same deterministic policy


def test_render_checkpoint_two_episodes(ckpts: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "x.mp4"
    argv = ["render", "--checkpoint", str(ckpts["carry"]), "--episodes", "2", "--out", str(out)]
    assert main([*argv, "--seconds", "1", "--width", "96", "--height", "64"]) == 0
    frames = iio.imread(out).astype(float)
    assert frames.ndim == 4 and frames.shape[1:] == (64, 96, 3) and 2 < len(frames) <= 60
    assert all(f.std() > 5.0 for f in frames)  # floor, sky and character: not a blank picture
    assert np.abs(np.diff(frames, axis=0)).mean() > 0.0  # the scene moves
    assert not math.isclose(np.abs(frames[0] - frames[-1]).mean(), 0.0)


def test_render_tiles_episodes(ckpts: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "tiles.mp4"
    argv = ["render", "--checkpoint", str(ckpts["carry"]), "--episodes", "3", "--tile", "--out", str(out)]
    assert main([*argv, "--seconds", "0.3", "--width", "48", "--height", "32"]) == 0
    frames = iio.imread(out)
    assert frames.shape[1:] == (64, 96, 3)  # 3 episodes -> a 2 x 2 grid of 48 x 32 tiles
    assert frames[0, 32:, 48:].max() == 0  # the unused fourth tile stays black


def test_shipped_sit_policy_evaluates_and_renders_without_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    shipped = Path(__file__).resolve().parents[2] / "policies" / "sit.pt"
    assert shipped.stat().st_size < 5e6  # a release file: policy + normalizer + config, no optimizer
    argv = ["--checkpoint", str(shipped), "--trials", "4", "--workers", "0", "--seconds", "2"]
    report = _eval_json(capsys, [*argv, *[a for t in TINY for a in ("--set", t)]])
    _check_summary(report, 4, 2.0)
    assert report["task"] == "sit" and report["policy_version"] > 0
    out = tmp_path / "sit.mp4"
    assert main(["render", "--checkpoint", str(shipped), "--episodes", "1", "--seconds", "1",
                 "--width", "96", "--height", "72", "--out", str(out)]) == 0  # fmt: skip
    assert iio.imread(out).shape[0] >= 20  # 30 fps x 1 s of real frames

"""Importers on real third-party files (../shared/data) and an AMASS look-alike fixture; the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from launch.cli.main import main
from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.humanoid.kinematics import forward_kinematics
from physhsi.motion import skeleton
from physhsi.motion.clip import load_clip
from physhsi.motion.importers.amass import import_amass
from physhsi.motion.importers.bvh import import_bvh, parse_bvh
from physhsi.motion.importers.poselib import import_poselib, read_poselib

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "motions"
pytestmark = pytest.mark.skipif(not DATA.exists(), reason="../shared/data not present")


def _poselib_world(path: Path) -> np.ndarray:
    """Poselib-style FK of the source file itself: local_translation + local rotations -> [T, J, 3]."""
    src = read_poselib(path)
    parents, offsets = src.parents, src.offsets
    pos, rot = [src.root_pos], [src.local_quat[:, 0]]
    for j in range(1, len(parents)):
        p = parents[j]
        pos.append(pos[p] + geo.quat_rotate(rot[p], offsets[j]))
        rot.append(geo.quat_mul(rot[p], src.local_quat[:, j]))
    return np.stack(pos, axis=1)


@pytest.mark.parametrize("name", ["amp_humanoid_walk", "amp_humanoid_run"])
def test_poselib_import_keeps_root_and_body_positions(name: str) -> None:
    path = DATA / "poselib" / f"{name}.npy"
    clip = import_poselib(path)
    assert clip.fps == 60.0 and clip.num_frames > 80
    expected = _poselib_world(path)
    np.testing.assert_allclose(clip.root_pos, expected[:, 0], atol=1e-6)
    body_pos, _ = forward_kinematics(clip.root_pos, clip.root_quat, clip.dof_pos)
    err = np.linalg.norm(body_pos - expected, axis=-1)
    assert err.max() < 0.02, f"max body error {err.max():.4f} m"
    assert np.all(clip.dof_pos >= constants.DOF_LOWER - 1e-9) and np.all(
        clip.dof_pos <= constants.DOF_UPPER + 1e-9
    )


def test_tpose_state_is_rejected_with_field() -> None:
    from physhsi.errors import DataError

    with pytest.raises(DataError, match="'__name__'"):
        import_poselib(DATA / "poselib" / "amp_humanoid_tpose.npy")


def _steps(clip_feet: np.ndarray, forward: np.ndarray) -> int:
    """Counts how often the leading foot (along the walking direction) changes."""
    lead = np.sign(np.sum((clip_feet[:, 0] - clip_feet[:, 1]) * forward, axis=-1))
    lead = lead[lead != 0]
    return int(np.sum(lead[1:] != lead[:-1]))


def test_cmu_bvh_walk_has_a_plausible_gait() -> None:
    clip = import_bvh(DATA / "bvh" / "cmu_131_01.bvh")
    assert clip.fps == 120.0 and clip.num_frames == 994
    body_pos, body_quat = forward_kinematics(clip.root_pos, clip.root_quat, clip.dof_pos)
    standing = np.quantile(clip.root_pos[:, 2], 0.9)
    assert 0.8 < standing < 1.0, standing
    feet = body_pos[:, [constants.BODY_INDEX["right_foot"], constants.BODY_INDEX["left_foot"]]]
    travel = clip.root_pos[-1, :2] - clip.root_pos[0, :2]
    assert np.linalg.norm(travel) > 2.0  # it walks a few metres
    fwd = np.append(travel / np.linalg.norm(travel), 0.0)
    assert _steps(feet, fwd) >= 4
    sole = skeleton.foot_sole_z(body_pos, body_quat)
    assert np.quantile(sole.min(axis=1), 0.05) == pytest.approx(0.0, abs=1e-6)  # put back on the floor
    head_up = body_pos[:, constants.BODY_INDEX["head"], 2] - clip.root_pos[:, 2]
    assert np.median(head_up) > 0.35  # upright: head above the pelvis


def test_cgspeed_tpose_frame_is_dropped() -> None:
    path = DATA / "bvh_cmu" / "143_18.bvh"
    assert parse_bvh(path).frames.shape[0] == 753
    clip = import_bvh(path)
    assert clip.num_frames == 752 and clip.fps == 60.0
    # sits twice: the pelvis drops well below its standing height for long stretches
    z = clip.root_pos[:, 2]
    assert z.max() > 0.8 and np.mean(z < 0.6) > 0.3


def test_amass_fixture_maps_smpl_joints(tmp_path: Path) -> None:
    t = 40
    poses = np.zeros((t, 156))
    poses[:, 0] = np.pi / 2  # SMPL body y-up -> z-up world, facing -y
    poses[:, 4 * 3] = np.deg2rad(np.linspace(0, 60, t))  # left knee flexes about SMPL x
    trans = np.column_stack([np.zeros(t), -np.linspace(0, 0.5, t), np.full(t, 0.95)])
    f = tmp_path / "walk_poses.npz"
    np.savez(f, poses=poses, trans=trans, mocap_framerate=np.array(120.0), betas=np.zeros(16))
    clip = import_amass(f)
    assert clip.fps == 120.0 and clip.num_frames == t
    np.testing.assert_allclose(np.degrees(geo.heading_angle(clip.root_quat)), -90.0, atol=3.0)
    knee = np.degrees(clip.dof_pos[:, constants.DOF_INDEX["left_knee"]])
    assert knee[-1] - knee[0] == pytest.approx(60.0, abs=3.0)
    assert abs(np.degrees(clip.dof_pos[-1, constants.DOF_INDEX["right_knee"]])) < 12.0
    moved = clip.root_pos[-1, :2] - clip.root_pos[0, :2]
    # the root follows the source translation, scaled by leg length (ours ~0.83 m vs SMPL ~0.81 m)
    assert moved[1] == pytest.approx(-0.5, rel=0.15) and abs(moved[0]) < 0.01


def test_cli_import_and_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "clips"
    src = [str(DATA / "poselib" / "amp_humanoid_run.npy"), str(DATA / "bvh_cmu" / "143_11.bvh")]
    assert main(["motions", "import", *src, "--out", str(out)]) == 0
    clip = load_clip(out / "143_11.npz")
    assert clip.num_frames == 657
    assert main(["motions", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "amp_humanoid_run" in text and "143_11" in text and "2 clips" in text
    bad = tmp_path / "map.yaml"
    bad.write_text("pelvis: Hips\nleft_thigh: NoSuchJoint\n")
    assert main(["motions", "import", src[1], "--out", str(out), "--mapping", str(bad)]) == 2
    assert "NoSuchJoint" in capsys.readouterr().err

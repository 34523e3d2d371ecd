"""Built-in synthesized clips are physically plausible, MEASURED with our MuJoCo forward kinematics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.humanoid.kinematics import forward_kinematics
from physhsi.motion import skeleton, synth
from physhsi.motion.clip import MotionClip, load_clip
from physhsi.motion.library import read_dataset

SLIDE_LIMIT = 0.02  # m, planted foot horizontal travel
FLOOR_TOLERANCE = 0.005  # m, IK residual allowed below z = 0
CONTACT_TOLERANCE = 0.03  # m, hips on seat / hands on box sides
FOOT_IDS = (constants.BODY_INDEX["right_foot"], constants.BODY_INDEX["left_foot"])


@pytest.fixture(scope="module")
def built() -> list[tuple[MotionClip, dict, float, np.ndarray, np.ndarray]]:
    out = []
    for clip, info, weight in synth.synthesize_all():
        bp, bq = forward_kinematics(clip.root_pos, clip.root_quat, clip.dof_pos)
        out.append((clip, info, weight, bp, bq))
    return out


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    idx = np.flatnonzero(mask)
    return [g for g in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if g.size]


def test_dataset_covers_every_skill(built: list) -> None:
    names = [c.name for c, *_ in built]
    for prefix in ("idle", "walk_", "sit_chair", "sit_sofa", "lie_bed", "lie_sofa", "carry_box"):
        assert any(n.startswith(prefix) for n in names), prefix
    assert len({c.obj.category for c, *_ in built if c.obj is not None}) >= 4


def test_planted_feet_do_not_slide(built: list) -> None:
    for clip, info, _, bp, bq in built:
        sole = skeleton.foot_sole_z(bp, bq)
        for side, body in enumerate(FOOT_IDS):
            planted = info["planted"][:, side]
            assert np.all(sole[planted, side] < 0.01), clip.name  # planted means on the floor
            for run in _runs(planted):
                slide = np.ptp(bp[run, body, :2], axis=0).max()
                assert slide <= SLIDE_LIMIT, f"{clip.name}: foot {side} slides {slide:.3f} m"


def test_no_body_below_the_floor(built: list) -> None:
    for clip, _, _, bp, bq in built:
        low = skeleton.geom_lowest_z(bp, bq).min()
        assert low >= -FLOOR_TOLERANCE, f"{clip.name}: a geom reaches {low:.4f} m"


def test_joint_limits_respected(built: list) -> None:
    for clip, *_ in built:
        assert np.all(clip.dof_pos >= constants.DOF_LOWER - 1e-9), clip.name
        assert np.all(clip.dof_pos <= constants.DOF_UPPER + 1e-9), clip.name


def test_hips_rest_on_the_seat_when_seated(built: list) -> None:
    pelvis = skeleton.GEOM_NAMES.index("pelvis")
    seen = 0
    for clip, info, _, bp, bq in built:
        if "seated" not in info:
            continue
        seen += 1
        seated = info["seated"]
        assert seated.sum() >= 30
        gap = skeleton.geom_lowest_z(bp[seated], bq[seated])[:, pelvis] - info["seat_h"]
        assert np.abs(gap).max() <= CONTACT_TOLERANCE, clip.name
        # over the seat: the pelvis is inside the seat footprint of the object
        local = geo.quat_rotate_inv(clip.obj.quat[seated], bp[seated, 0] - clip.obj.pos[seated])
        assert np.all(np.abs(local[:, :2]) <= clip.obj.dims[:2] / 2), clip.name
    assert seen >= 3


def test_lying_body_rests_on_the_bed(built: list) -> None:
    pelvis, torso = skeleton.GEOM_NAMES.index("pelvis"), skeleton.GEOM_NAMES.index("torso")
    for clip, info, _, bp, bq in built:
        if "lying" not in info:
            continue
        low = skeleton.geom_lowest_z(bp[info["lying"]], bq[info["lying"]])
        for g in (pelvis, torso):
            assert np.abs(low[:, g] - info["bed_h"]).max() <= CONTACT_TOLERANCE, clip.name
        up = geo.quat_rotate(clip.root_quat[info["lying"]], np.array([0.0, 0.0, 1.0]))
        assert np.all(np.abs(up[:, 2]) < 0.2), clip.name  # the spine is horizontal


def test_hands_touch_the_box_sides_while_carried(built: list) -> None:
    hands = [constants.BODY_INDEX["right_hand"], constants.BODY_INDEX["left_hand"]]
    for clip, info, _, bp, _ in built:
        if "held" not in info:
            continue
        held, obj = info["held"], clip.obj
        local = geo.quat_rotate_inv(obj.quat[held][:, None], bp[held][:, hands] - obj.pos[held][:, None])
        gap = np.abs(local[..., 1]) - obj.dims[1] / 2 - 0.04  # hand sphere surface to side face
        assert np.abs(gap).max() <= CONTACT_TOLERANCE, clip.name
        assert np.all(np.abs(local[..., [0, 2]]) <= obj.dims[[0, 2]] / 2), clip.name
        assert np.all(np.sign(local[:, 0, 1]) != np.sign(local[:, 1, 1])), clip.name  # one hand each side
        lifted = obj.pos[held, 2] - obj.dims[2] / 2
        assert lifted.max() > 0.5 and np.all(obj.pos[:, 2] - obj.dims[2] / 2 >= -1e-9)
        moving = np.linalg.norm(np.diff(obj.pos, axis=0), axis=1) > 1e-9
        assert np.all(held[1:][moving] | held[:-1][moving]), clip.name


def test_synthesis_is_deterministic_and_writes_a_dataset(tmp_path: Path, built: list) -> None:
    dataset = synth.write_builtin(tmp_path)
    entries = read_dataset(dataset)
    assert len(entries) == len(built)
    for (path, weight), (clip, _, w, *_) in zip(entries, built, strict=True):
        back = load_clip(path)
        np.testing.assert_array_equal(back.dof_pos, clip.dof_pos)
        assert weight == w
    assert synth.ensure_builtin(tmp_path / "cache").exists()

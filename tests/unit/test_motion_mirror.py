"""Left/right mirroring of clips: the mirrored pose's bodies are the mirror images of the original's."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physhsi.humanoid import constants, kinematics
from physhsi.motion.clip import load_clip
from physhsi.motion.mirror import dof_mirror, mirror_clip, mirror_points

DATA = Path(__file__).parents[2] / "physhsi/data/motions"


def _swap_bodies() -> np.ndarray:
    names = [
        n.replace("right_", "@").replace("left_", "right_").replace("@", "left_")
        for n in constants.BODY_NAMES
    ]
    return np.array([constants.BODY_INDEX[n] for n in names])


def test_mirrored_bodies_are_the_reflection_of_the_originals() -> None:
    clip = load_clip(DATA / "walk_amp_humanoid_walk.npz")
    mirrored = mirror_clip(clip)
    pos, _ = kinematics.forward_kinematics(clip.root_pos, clip.root_quat, clip.dof_pos)
    mpos, _ = kinematics.forward_kinematics(mirrored.root_pos, mirrored.root_quat, mirrored.dof_pos)
    np.testing.assert_allclose(mpos, mirror_points(pos)[:, _swap_bodies()], atol=1e-6)
    assert mirrored.name == clip.name + "_mirrored"


def test_mirroring_twice_is_the_identity_and_keeps_joint_limits() -> None:
    clip = load_clip(DATA / "sit_cmu_143_18.npz")
    twice = mirror_clip(mirror_clip(clip))
    np.testing.assert_allclose(twice.dof_pos, clip.dof_pos)
    np.testing.assert_allclose(twice.root_quat, clip.root_quat)
    assert clip.obj is not None and twice.obj is not None
    np.testing.assert_allclose(twice.obj.targets, clip.obj.targets)
    perm, sign = dof_mirror()
    # the humanoid is symmetric: each DoF's limits are its counterpart's, reflected
    lo = np.where(sign > 0, constants.DOF_LOWER[perm], -constants.DOF_UPPER[perm])
    np.testing.assert_allclose(lo, constants.DOF_LOWER)


def test_the_seat_stays_under_the_mirrored_hips() -> None:
    clip = load_clip(DATA / "sit_cmu_143_18.npz")
    m = mirror_clip(clip)
    assert clip.obj is not None and m.obj is not None
    from physhsi import geometry as geo

    def seat_offset(c):  # type: ignore[no-untyped-def]
        seat = c.obj.pos + geo.quat_rotate(c.obj.quat, c.obj.targets[0][None])
        return seat - c.root_pos

    np.testing.assert_allclose(seat_offset(m), mirror_points(seat_offset(clip)), atol=1e-9)

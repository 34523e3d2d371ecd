"""flatten_feet: retargeted mocap soles tilted 10-23 degrees while planted come out flat; flat feet stay."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import placement, skeleton
from physhsi.motion.synth import idle


def _sole_tilt_deg(clip, foot: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    _, quat = skeleton.fk(clip.root_pos, clip.root_quat, clip.dof_pos)
    up = geo.quat_rotate(quat[:, constants.BODY_INDEX[foot]], np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arccos(np.clip(up[:, 2], -1.0, 1.0)))


def test_a_constant_ankle_offset_is_removed_and_flat_feet_are_kept() -> None:
    flat, _ = idle(2.0)
    assert _sole_tilt_deg(flat, "right_foot").max() < 2.0
    same, info = placement.flatten_feet(flat)
    np.testing.assert_allclose(same.dof_pos, flat.dof_pos)  # below the 3-degree threshold: untouched
    assert info["right_foot_tilt_deg"] < 3.0
    # A bone-offset error: the right ankle pitched by a constant 15 degrees in every frame.
    dof = flat.dof_pos.copy()
    dof[:, constants.DOF_INDEX["right_ankle_y"]] += np.deg2rad(15.0)
    tilted = replace(flat, dof_pos=dof)
    assert _sole_tilt_deg(tilted, "right_foot").min() > 12.0
    fixed, info = placement.flatten_feet(tilted)
    assert info["right_foot_tilt_deg"] > 12.0
    assert _sole_tilt_deg(fixed, "right_foot").max() < 2.0
    np.testing.assert_allclose(
        fixed.dof_pos[:, constants.DOF_INDEX["left_ankle_y"]], dof[:, constants.DOF_INDEX["left_ankle_y"]]
    )

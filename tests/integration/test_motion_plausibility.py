"""Plausibility bounds on every shareable third-party clip after import and on every built-in clip.

Velocities are measured where the library uses them: after resampling to the 30 Hz control rate. The
bounds come from the data after the continuity fix (largest: 21.8 rad/s, a right-shoulder twist glitch
in the CMU 131_01 source itself; 3.9 m/s root speed in the AMP run). Before the fix, the Euler branch
flips near 90 degrees of flexion gave about 90 rad/s (a jump of pi in one frame, e.g. 75_18 frames 59-68).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physhsi.motion.builtin_real import import_any
from physhsi.motion.clip import MotionClip, load_clip
from physhsi.motion.library import read_dataset, resample
from physhsi.motion.synth import ensure_builtin

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "motions"
MAX_DOF_SPEED = 25.0  # rad/s at 30 Hz
MAX_ROOT_SPEED = 6.0  # m/s at 30 Hz (the AMP run peaks at 3.9)
HZ = 30.0
SHAREABLE = [
    *(f"bvh_cmu/{n}.bvh" for n in ("143_18", "143_11", "75_18", "75_20", "77_18", "79_25", "115_06")),
    "bvh/cmu_131_01.bvh",
    "poselib/amp_humanoid_walk.npy",
    "poselib/amp_humanoid_run.npy",
    *(f"deepmimic/humanoid3d_{n}.txt" for n in ("walk", "run", "getup_faceup")),
]


def speeds(clip: MotionClip) -> tuple[float, float]:
    """Returns (max |DoF velocity| rad/s, max root speed m/s) of `clip` resampled to 30 Hz."""
    r = resample(clip, HZ)
    dof = float(np.abs(np.diff(r["dof_pos"], axis=0)).max() * HZ)
    root = float(np.linalg.norm(np.diff(r["root_pos"], axis=0), axis=1).max() * HZ)
    return dof, root


@pytest.mark.skipif(not DATA.exists(), reason="../shared/data not present")
@pytest.mark.parametrize("file", SHAREABLE)
def test_imported_clip_is_continuous_and_plausible(file: str) -> None:
    dof, root = speeds(import_any(DATA / file))
    assert dof <= MAX_DOF_SPEED, f"{file}: DoF speed {dof:.1f} rad/s"
    assert root <= MAX_ROOT_SPEED, f"{file}: root speed {root:.2f} m/s"


def test_every_builtin_clip_is_plausible() -> None:
    for path, _ in read_dataset(ensure_builtin()):
        clip = load_clip(path)
        dof, root = speeds(clip)
        assert dof <= MAX_DOF_SPEED, f"{clip.name}: DoF speed {dof:.1f} rad/s"
        assert root <= MAX_ROOT_SPEED, f"{clip.name}: root speed {root:.2f} m/s"
        q = clip.root_quat
        assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0), f"{clip.name}: root quaternion sign flip"


def test_builtin_names_carry_the_skill_prefixes() -> None:
    names = [p.stem for p, _ in read_dataset(ensure_builtin())]
    skills = {n.split("_")[0] for n in names}
    assert skills == {"idle", "walk", "sit", "lie", "carry"}
    assert any(n.startswith("sit_cmu_") for n in names) and any(n.startswith("carry_cmu_") for n in names)
    for path, _ in read_dataset(ensure_builtin()):
        clip = load_clip(path)
        skill = clip.name.split("_")[0]
        expected = {"sit": ("chair", "sofa"), "lie": ("bed", "sofa"), "carry": ("box",)}.get(skill)
        assert (
            (clip.obj is None)
            if expected is None
            else (clip.obj is not None and clip.obj.category in expected)
        )

"""The built-in motion dataset from real motion capture: a reproducible one-off conversion.

`python -m physhsi.motion.builtin_real [--src ../shared/data/motions] [--out physhsi/data/motions]`
imports the third-party clips that may ship (CMU BVH, IsaacGymEnvs poselib walk / run, DeepMimic getup)
with our own importers, resamples them to 30 fps, cuts / reverses them, puts the feet on the floor over
standing frames, places each interaction clip's object from its contacts (`physhsi.motion.placement`),
adds the synthesized clips of skills no real clip covers, and writes float32 `.npz` clips plus
`dataset.yaml` into the package data folder, where `synth.ensure_builtin` finds them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from physhsi.motion import placement, skeleton, synth
from physhsi.motion.clip import MotionClip, save_clip
from physhsi.motion.importers.bvh import import_bvh
from physhsi.motion.importers.continuity import continuous_dofs, continuous_quats
from physhsi.motion.importers.deepmimic import import_deepmimic
from physhsi.motion.importers.poselib import import_poselib
from physhsi.motion.library import resample

FPS = 30.0
PACKAGE_DIR = Path(__file__).resolve().parents[1] / "data" / "motions"
DEFAULT_SRC = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "motions"
BUILTIN_VERSION = 3  # bump when the conversion changes


@dataclass(frozen=True)
class Spec:
    """One built-in clip: `name` (skill prefix first), source `file` (relative to the source folder),
    `kind` (walk / idle / sit / lie / carry), optional cut [start_s, stop_s) of the source, `reverse`,
    and for carry clips the pick-up / put-down search windows (s, after cutting; None = none)."""

    name: str
    file: str
    kind: str
    cut: tuple[float, float] | None = None
    reverse: bool = False
    pick: tuple[float, float] | None = None
    put: tuple[float, float] | None = None
    weight: float = 1.0


SPECS: tuple[Spec, ...] = (
    # CMU 131_01 ("start, walk, stop") is not used: its retarget holds one foot 0.5-0.8 m up for seconds
    # with the pelvis down to 0.54 m (seen in FK of the import), which no walking policy should copy.
    Spec("walk_cmu_143_11", "bvh_cmu/143_11.bvh", "walk", cut=(0.8, 3.8)),
    Spec("walk_amp_humanoid_walk", "poselib/amp_humanoid_walk.npy", "walk"),
    Spec("walk_amp_humanoid_run", "poselib/amp_humanoid_run.npy", "walk"),
    Spec("idle_cmu_143_11", "bvh_cmu/143_11.bvh", "idle", cut=(0.0, 1.4)),
    Spec("idle_cmu_79_25", "bvh_cmu/79_25.bvh", "idle", cut=(0.0, 2.0)),
    Spec("sit_cmu_143_18", "bvh_cmu/143_18.bvh", "sit", weight=1.5),
    Spec("sit_cmu_75_18", "bvh_cmu/75_18.bvh", "sit", weight=1.5),
    Spec("lie_cmu_77_18_reversed", "bvh_cmu/77_18.bvh", "lie", reverse=True),
    Spec("lie_deepmimic_getup_reversed", "deepmimic/humanoid3d_getup_faceup.txt", "lie", reverse=True),
    Spec("carry_cmu_143_11", "bvh_cmu/143_11.bvh", "carry", pick=(3.5, 5.0), put=(8.0, 9.3), weight=1.5),
    Spec("carry_cmu_115_06", "bvh_cmu/115_06.bvh", "carry", pick=(1.0, 2.2), weight=1.5),
    Spec("carry_cmu_79_25", "bvh_cmu/79_25.bvh", "carry", weight=1.5),
)
# Skills no real clip covers: lying on a raised bed or sofa (the real lie-downs are to the floor) and
# sitting on a sofa. These synthesized clips stay in the built-in set.
KEPT_SYNTH: tuple[tuple[str, tuple[float, str]], ...] = (
    ("lie", (0.50, "bed")),
    ("lie", (0.43, "sofa")),
    ("sit", (0.43, "sofa")),
)


def import_any(path: Path) -> MotionClip:
    """Returns our clip of a BVH, poselib `.npy` or DeepMimic `.txt` file (by suffix)."""
    if path.suffix == ".bvh":
        return import_bvh(path)
    if path.suffix == ".npy":
        return import_poselib(path)
    return import_deepmimic(path)


def to_fps(clip: MotionClip, fps: float = FPS) -> MotionClip:
    """Returns `clip` resampled to `fps` (linear / slerp, as the library does), root quats sign-continuous."""
    r = resample(clip, fps)
    return replace(clip, fps=fps, root_pos=r["root_pos"], root_quat=continuous_quats(r["root_quat"]),
                   dof_pos=r["dof_pos"], obj=None)  # fmt: skip


def reversed_clip(clip: MotionClip) -> MotionClip:
    """Returns `clip` played backwards (object track included)."""
    obj = (
        clip.obj if clip.obj is None else replace(clip.obj, pos=clip.obj.pos[::-1], quat=clip.obj.quat[::-1])
    )
    return replace(clip, root_pos=clip.root_pos[::-1].copy(), root_quat=clip.root_quat[::-1].copy(),
                   dof_pos=clip.dof_pos[::-1].copy(), obj=obj)  # fmt: skip


def build_clip(spec: Spec, src_dir: Path) -> tuple[MotionClip, dict[str, float]]:
    """Returns the built-in clip of `spec` (30 fps, on the floor, object placed) and its measurements."""
    clip = to_fps(import_any(src_dir / spec.file))
    if spec.cut is not None:
        clip = clip.sliced(round(spec.cut[0] * FPS), round(spec.cut[1] * FPS) + 1)
    if spec.reverse:
        clip = reversed_clip(clip)
    if spec.file.endswith(".bvh"):  # retargeted CMU feet: tilted soles (see placement.flatten_feet)
        clip, _ = placement.flatten_feet(clip)
    clip = placement.floor_on_standing(clip)
    clip = replace(
        clip, name=spec.name, source=f"{spec.file} (physhsi.motion.builtin_real v{BUILTIN_VERSION})"
    )
    info: dict[str, float] = {}
    if spec.kind == "sit":
        clip, info = placement.place_chair(clip)
    elif spec.kind == "lie":
        clip, info = placement.place_bed(clip)
    elif spec.kind == "carry":
        clip, info = placement.place_box(clip, spec.pick, spec.put)
    return clip, info


def build(out_dir: Path = PACKAGE_DIR, src_dir: Path = DEFAULT_SRC) -> Path:
    """Writes every built-in clip (real + kept synthesized, float32) and `dataset.yaml` into `out_dir`;
    returns the dataset YAML path. Prints one line per clip with its measurements."""
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for spec in SPECS:
        clip, info = build_clip(spec, src_dir)
        save_clip(clip, out_dir / f"{clip.name}.npz", dtype=np.float32)
        entries.append({"file": f"{clip.name}.npz", "weight": spec.weight})
        facts = " ".join(f"{k}={v:.3f}" for k, v in info.items())
        print(f"{clip.name:32s} {clip.num_frames:4d} frames {clip.duration:5.1f} s {facts}")
    for kind, args in KEPT_SYNTH:
        clip, _ = (synth.lie if kind == "lie" else synth.sit)(*args)
        clip = replace(
            clip, dof_pos=continuous_dofs(skeleton.dofs_to_local_quats(clip.dof_pos))
        )  # hip z flips
        save_clip(clip, out_dir / f"{clip.name}.npz", dtype=np.float32)
        entries.append({"file": f"{clip.name}.npz", "weight": 1.0})
        print(f"{clip.name:32s} {clip.num_frames:4d} frames (synthesized, kept)")
    dataset = out_dir / "dataset.yaml"
    body = {"builtin_version": BUILTIN_VERSION, "motions": entries}
    dataset.write_text(yaml.safe_dump(body, sort_keys=False))
    return dataset


def main(argv: list[str] | None = None) -> int:
    """Command line: rebuild the packaged built-in dataset from the third-party source clips."""
    p = argparse.ArgumentParser(prog="python -m physhsi.motion.builtin_real", description=__doc__)
    p.add_argument("--src", type=Path, default=DEFAULT_SRC, help="folder of the third-party motions")
    p.add_argument("--out", type=Path, default=PACKAGE_DIR, help="output folder (the package data)")
    args = p.parse_args(argv)
    print(build(args.out, args.src))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

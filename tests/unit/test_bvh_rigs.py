"""BVH from any rig: files written here in each naming convention round-trip to the joint angles they hold."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from launch.cli.main import main
from physhsi import geometry as geo
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion import skeleton
from physhsi.motion.importers.bvh import import_bvh
from physhsi.motion.importers.bvh_mapping import name_key, name_side
from physhsi.motion.importers.retarget import _pelvis_alignment

_M = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # BVH y-up (x, y, z) -> ours (y, z, x)
FPS = 30.0
T = 45


@dataclass(frozen=True)
class Joint:
    """One BVH joint: name, parent name, offset in our z-up frame (m), and our body it carries (or None)."""

    name: str
    parent: str | None
    offset: np.ndarray
    body: str | None


def _rest_offsets() -> np.ndarray:
    """Returns our bodies' rest offsets [15, 3] from their parents (z up, m; the pelvis at the origin)."""
    pos = skeleton.fk(np.zeros(3), geo.quat_identity(), np.zeros(constants.NUM_DOFS))[0]
    return np.array(
        [pos[b] - pos[constants.PARENTS[b]] if b else np.zeros(3) for b in range(constants.NUM_BODIES)]
    )


def rig(names: dict[str, str], extras: dict[str, tuple[str, float]]) -> list[Joint]:
    """Returns our skeleton under the joint `names` {body: joint}, with `extras` {joint: (the mapped joint
    it is inserted above, fraction of that joint's offset it takes)} as identity-rotation helper joints."""
    off = _rest_offsets()
    joints: list[Joint] = []
    for b, body in enumerate(constants.BODY_NAMES):
        parent = None if b == 0 else names[constants.BODY_NAMES[constants.PARENTS[b]]]
        rest = off[b].copy()
        for extra, (below, frac) in extras.items():
            if below == names[body]:
                joints.append(Joint(extra, parent, off[b] * frac, None))
                parent, rest = extra, rest - off[b] * frac
        joints.append(Joint(names[body], parent, rest, body))
    return joints


def _motion(fps: float = FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns (root_pos [T, 3], root_quat [T, 4], dof_pos [T, 28]) sampled at `fps`: smooth, inside the
    limits."""
    t = np.arange(T) / fps
    rng = np.random.default_rng(3)
    centre = np.clip(0.0, constants.DOF_LOWER + 0.35, constants.DOF_UPPER - 0.35)
    dof = centre + 0.3 * np.sin(2 * np.pi * 0.8 * t[:, None] + rng.uniform(0, 6, constants.NUM_DOFS))
    yaw = 0.6 + 0.5 * t
    root_quat = geo.quat_mul(
        geo.quat_from_axis_angle(np.array([0, 0, 1.0]), yaw),
        geo.quat_from_axis_angle(np.array([1.0, 0, 0]), 0.15 * np.sin(3 * t)),
    )
    root_pos = np.stack([0.8 * t, 0.2 * t, 0.95 + 0.02 * np.sin(4 * t)], axis=-1)
    return root_pos, root_quat, dof


def _euler(q: np.ndarray, order: str) -> np.ndarray:
    """Returns degrees [T, 3] of the y-up version of z-up rotations `q` [T, 4] in intrinsic `order`."""
    mats = _M.T @ geo.quat_to_matrix(q) @ _M
    return Rotation.from_matrix(mats).as_euler(order.upper(), degrees=True)


def write_bvh(
    path: Path, joints: list[Joint], orders: list[str], units: float, sep: str = " ", fps: float = FPS,
    shout: bool = False,
) -> Path:  # fmt: skip
    """Writes the `_motion()` of `joints` as a y-up BVH (file units = metres x `units`); joint k rotates in
    `orders[k % len]` (e.g. 'ZXY'). The root gets a non-zero offset, subtracted from its positions;
    `shout` writes channel names in capitals and a blank line after MOTION, as some exporters do."""
    root_pos, root_quat, dof = _motion(fps)
    local = skeleton.dofs_to_local_quats(dof)
    local[:, 0] = root_quat
    root_off = np.array([0.3, -0.1, 0.5])
    children: dict[str | None, list[int]] = {}
    for k, j in enumerate(joints):
        children.setdefault(j.parent, []).append(k)
    lines, cols = ["HIERARCHY"], []

    def emit(k: int, depth: int) -> None:
        j, pad, order = joints[k], sep * depth, orders[k % len(orders)]
        off = (root_off if k == 0 else j.offset) @ _M * units  # ours -> BVH: M^T v
        lines.append(f"{pad}{'ROOT' if k == 0 else 'JOINT'} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}{sep}OFFSET{sep}" + sep.join(f"{v:.6f}" for v in off))
        rot = [f"{a}ROTATION" if shout else f"{a}rotation" for a in order]
        chans = ["Xposition", "Yposition", "Zposition", *rot] if k == 0 else rot
        lines.append(f"{pad}{sep}CHANNELS {len(chans)} " + " ".join(chans))
        q = local[:, constants.BODY_INDEX[j.body]] if j.body else geo.quat_identity((T,))
        if k == 0:
            cols.append((root_pos @ _M) * units - off)
        cols.append(_euler(q, order))
        for c in children.get(j.name, []):
            emit(c, depth + 1)
        if not children.get(j.name):
            lines.extend(
                [f"{pad}{sep}End Site", f"{pad}{sep}{{", f"{pad}{sep}{sep}OFFSET 0 0 1", f"{pad}{sep}}}"]
            )
        lines.append(f"{pad}}}")

    emit(0, 0)
    frames = np.concatenate(cols, axis=1)
    lines += ["MOTION", *([""] if shout else []), f"Frames:{sep}{T}", f"Frame Time:{sep}{1 / fps:.7f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in frames]
    path.write_text("\n".join(lines) + "\n")
    return path


_MIXAMO_LIMBS = {"upper_arm": "Arm", "lower_arm": "ForeArm", "hand": "Hand", "thigh": "UpLeg", "shin": "Leg", "foot": "Foot"}  # fmt: skip
_POSER_LIMBS = {"upper_arm": "Shldr", "lower_arm": "ForeArm", "hand": "Hand", "thigh": "Thigh", "shin": "Shin", "foot": "Foot"}  # fmt: skip
_BLENDER_LIMBS = {"upper_arm": "upper_arm", "lower_arm": "forearm", "hand": "hand", "thigh": "thigh", "shin": "shin", "foot": "foot"}  # fmt: skip
_UNREAL_LIMBS = {"upper_arm": "upperarm", "lower_arm": "lowerarm", "hand": "hand", "thigh": "thigh", "shin": "calf", "foot": "foot"}  # fmt: skip


def _named(
    pelvis: str, torso: str, head: str, limbs: dict[str, str], style: str = "prefix"
) -> dict[str, str]:
    out = {"pelvis": pelvis, "torso": torso, "head": head}
    for side, (lp, sp) in {"left": ("Left", "l"), "right": ("Right", "r")}.items():
        for b, j in limbs.items():
            out[f"{side}_{b}"] = {
                "prefix": lp + j,
                "short": sp + j,
                "suffix": f"{j}_{sp}",
                "dot": f"DEF-{j}.{sp.upper()}",
            }[style]
    return out


def _mixamo(prefix: str) -> tuple[dict[str, str], dict[str, tuple[str, float]]]:
    names = {b: prefix + j for b, j in _named("Hips", "Spine2", "Head", _MIXAMO_LIMBS).items()}
    extras = {prefix + "Spine": (names["torso"], 0.4), prefix + "Spine1": (names["torso"], 0.3),
              prefix + "Neck": (names["head"], 0.5), prefix + "LeftShoulder": (names["left_upper_arm"], 0.4),
              prefix + "RightShoulder": (names["right_upper_arm"], 0.4)}  # fmt: skip
    return names, extras


RIGS = {
    # name: (joint names, helper joints, mapping expected to be reported)
    "mixamo_prefixed": (*_mixamo("mixamorig:"), "preset mixamo"),
    "mixamo": (*_mixamo(""), "preset mixamo"),
    "cmu": (_named("Hips", "Spine1", "Head", _MIXAMO_LIMBS),
            {"LowerBack": ("Spine1", 0.3), "Spine": ("Spine1", 0.3), "Neck": ("Head", 0.5),
             "LHipJoint": ("LeftUpLeg", 0.5), "RHipJoint": ("RightUpLeg", 0.5)}, "preset cmu"),
    "plain": (_named("Hips", "Spine", "Head", _MIXAMO_LIMBS), {"Neck": ("Head", 0.4)}, "preset plain"),
    "poser": (_named("hip", "chest", "head", _POSER_LIMBS, "short"),
              {"abdomen": ("chest", 0.5), "lCollar": ("lShldr", 0.3), "rCollar": ("rShldr", 0.3)}, "auto"),
    "unreal": (_named("pelvis", "spine_03", "head", _UNREAL_LIMBS, "suffix"),
               {"spine_01": ("spine_03", 0.5), "neck_01": ("head", 0.5), "clavicle_l": ("upperarm_l", 0.3),
                "clavicle_r": ("upperarm_r", 0.3)}, "auto"),
    # Blender / Rigify deform bones: 'DEF-' prefix, '.L' / '.R' suffixes, the hips bone named 'spine'.
    "blender": (_named("DEF-spine", "DEF-spine.003", "DEF-head", _BLENDER_LIMBS, "dot"),
                {"DEF-spine.001": ("DEF-spine.003", 0.5), "DEF-shoulder.L": ("DEF-upper_arm.L", 0.3),
                 "DEF-shoulder.R": ("DEF-upper_arm.R", 0.3)}, "auto"),
}  # fmt: skip
ORDERS = {"mixamo_prefixed": ["ZXY"], "mixamo": ["ZYX", "XYZ"], "cmu": ["ZYX"], "plain": ["XYZ"],
          "poser": ["YXZ", "ZXY", "XZY"], "unreal": ["YZX", "ZYX", "XYZ", "ZXY"], "blender": ["XZY", "YXZ"]}  # fmt: skip
UNITS = {"mixamo_prefixed": 100.0, "mixamo": 100.0, "cmu": 1 / 0.056444, "plain": 1.0, "poser": 1 / 0.0254,
         "unreal": 100.0, "blender": 1.0}  # fmt: skip


RATES = {"mixamo_prefixed": 30.0, "mixamo": 24.0, "cmu": 120.0, "plain": 30.0, "poser": 60.0, "unreal": 30.0,
         "blender": 25.0}  # fmt: skip


@pytest.mark.parametrize("rig_name", list(RIGS))
def test_rig_round_trips_to_the_joint_angles_it_holds(rig_name: str, tmp_path: Path) -> None:
    names, extras, how = RIGS[rig_name]
    sep = "\t" if rig_name in ("plain", "unreal") else " "
    fps = RATES[rig_name]
    joints = rig(names, extras)
    path = write_bvh(
        tmp_path / f"{rig_name}.bvh", joints, ORDERS[rig_name], UNITS[rig_name], sep, fps, rig_name == "poser"
    )
    lines: list[str] = []
    clip = import_bvh(path, report=lines.append)
    assert len(lines) == 1 and f"mapping {how}:" in lines[0] and f"pelvis={names['pelvis']}" in lines[0]
    assert clip.fps == fps and clip.num_frames == T
    root_pos, root_quat, dof = _motion(fps)
    # Interior frames (the 20 ms smoothing pads the ends): it barely touches a 0.8 Hz motion.
    trim = int(np.ceil(3 * 0.02 * fps)) + 1
    err = np.abs(clip.dof_pos - dof)[trim:-trim]
    worst = constants.DOF_NAMES[int(np.argmax(err.max(axis=0)))]
    assert err.max() < 0.03, f"{rig_name}: max DoF error {err.max():.3f} rad at {worst}"
    dots = np.abs(np.sum(clip.root_quat * root_quat, axis=-1))
    assert dots.min() > 0.9999
    moved = clip.root_pos - clip.root_pos[0]
    np.testing.assert_allclose(moved, root_pos - root_pos[0], atol=2e-3)  # same legs: scale 1


def test_spine_on_the_hips_maps_the_torso_to_the_chest(tmp_path: Path) -> None:
    """A plain rig whose `Spine` has zero offset (on the hips) under the chest the arms hang from: the
    preset takes the chest, and a --mapping onto the zero-length Spine still aligns the pelvis."""
    names = _named("Hips", "Chest", "Head", _MIXAMO_LIMBS)
    joints = rig(names, {"Spine": ("Chest", 0.0), "Neck": ("Head", 0.4)})
    assert next(j for j in joints if j.name == "Spine").offset.tolist() == [0.0, 0.0, 0.0]
    path = write_bvh(tmp_path / "spine0.bvh", joints, ["XYZ"], 1.0)
    _, root_quat, dof = _motion()
    lines: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's 'invalid value encountered in divide' fails the test
        clip = import_bvh(path, report=lines.append)
        forced = import_bvh(path, mapping=dict(names, torso="Spine"))
    assert "mapping preset plain: pelvis=Hips, torso=Chest" in lines[0]
    err = np.abs(clip.dof_pos - dof)[4:-4]
    assert err.max() < 0.03, (
        f"max DoF error {err.max():.3f} rad at {constants.DOF_NAMES[int(np.argmax(err.max(axis=0)))]}"
    )
    for c in (clip, forced):  # the pelvis frame: up walks past the zero-length bone to the head
        assert np.abs(np.sum(c.root_quat * root_quat, axis=-1)).min() > 0.9999
        assert np.isfinite(c.dof_pos).all()


def test_pelvis_alignment_walks_past_a_zero_length_torso_bone() -> None:
    """A source rest pose = ours turned 30 deg about z, with its torso joint moved onto the pelvis: the
    pelvis alignment is still that turn (the up vector goes to the head), with no numpy warning."""
    ours = skeleton.fk(np.zeros(3), geo.quat_identity(), np.zeros(constants.NUM_DOFS))[0]
    turn = geo.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(np.pi / 6))
    rest = ours @ geo.quat_to_matrix(turn).T
    rest[constants.BODY_INDEX["torso"]] = rest[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = _pelvis_alignment(rest, ours, dict(constants.BODY_INDEX))
    assert abs(float(np.dot(q, turn))) == pytest.approx(1.0, abs=1e-9)


def test_mapping_override_wins_and_unknown_joint_is_named(tmp_path: Path) -> None:
    names, extras, _ = RIGS["plain"]
    path = write_bvh(tmp_path / "plain.bvh", rig(names, extras), ["XYZ"], 1.0)
    override = dict(names, torso="Neck", head="Head")  # maps the torso one joint higher
    lines: list[str] = []
    clip = import_bvh(path, mapping=override, report=lines.append)
    assert "mapping from --mapping: pelvis=Hips, torso=Neck" in lines[0]
    assert clip.num_frames == T
    with pytest.raises(DataError, match=r"plain\.bvh: mapping names unknown joint 'Chest'"):
        import_bvh(path, mapping=dict(names, torso="Chest"))


def test_skeleton_without_limbs_is_refused_in_one_line(tmp_path: Path) -> None:
    names = {b: b.title().replace("_", "") for b in constants.BODY_NAMES}
    full = rig(names, {})
    keep = {"Pelvis", "Torso", "Head"}
    joints = [j for j in full if j.name in keep]
    path = write_bvh(tmp_path / "stub.bvh", joints, ["ZXY"], 1.0)
    with pytest.raises(DataError) as err:
        import_bvh(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: cannot map this skeleton (3 joints")
    assert "left_thigh" in msg and "--mapping" in msg


def test_cli_prints_the_mapping_chosen(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    names, extras, _ = RIGS["mixamo_prefixed"]
    path = write_bvh(tmp_path / "mix.bvh", rig(names, extras), ["ZXY"], 100.0)
    assert main(["motions", "import", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "mapping preset mixamo: pelvis=mixamorig:Hips, torso=mixamorig:Spine2" in out
    assert (tmp_path / "out" / "mix.npz").is_file()


@pytest.mark.parametrize(
    ("name", "side", "key"),
    [("mixamorig:LeftUpLeg", "left", "upleg"), ("upperarm_r", "right", "upperarm"), ("lShldr", "left", "shldr"),
     ("Bip01 R Thigh", "right", "thigh"), ("Spine1", None, "spine1"), ("RightForeArm", "right", "forearm")],
)  # fmt: skip
def test_joint_names_split_into_side_and_key(name: str, side: str | None, key: str) -> None:
    assert name_side(name) == side and name_key(name) == key


def test_bad_scale_and_unguessable_units_name_the_problem(tmp_path: Path) -> None:
    names, extras, _ = RIGS["plain"]
    path = write_bvh(tmp_path / "giant.bvh", rig(names, extras), ["XYZ"], 1e5)  # legs 85 km long
    with pytest.raises(DataError, match=r"giant\.bvh: cannot guess the BVH unit scale .*pass --scale"):
        import_bvh(path)
    with pytest.raises(DataError, match=r"--scale: expected 'auto' or a positive number"):
        import_bvh(path, scale="big")
    clip = import_bvh(path, scale=1e-5)
    assert clip.num_frames == T

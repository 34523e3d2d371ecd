"""Choosing the joint mapping {our body: BVH joint} for a BVH skeleton from any rig.

1. Presets, matched on names with any namespace prefix removed (`mixamorig:Hips` -> `Hips`): `mixamo`
   (Spine / Spine1 / Spine2, LeftArm / LeftForeArm, LeftUpLeg / LeftLeg), `cmu` (cgspeed: Spine1, no
   Spine2), `cmu_acclaim` (LeftHip / LeftKnee / LeftShoulder / LeftElbow) and `plain` (Hips, Spine,
   LeftUpLeg, LeftArm, ...: the common minimal naming). The first preset whose joints all exist wins;
   its torso is then the joint both upper arms descend from (the chest), when that lies between the
   pelvis and the head, since rigs differ in which spine joint the arms hang from.
2. Otherwise `auto_mapping`: each joint name is split into tokens (camelCase, `_`, `.`, spaces, digits),
   its side read from a `left`/`l`/`right`/`r` token (else from the sign of its rest x offset, left = +x
   as in CMU), and the rest compared with per-body synonyms (difflib ratio, earlier synonyms weigh more).
   Each limb chain (thigh -> shin -> foot, upper arm -> lower arm -> hand) then takes the best-scoring
   candidates that respect the hierarchy: each a descendant of the previous one and of the pelvis. The
   torso is the joint both upper arms descend from (the chest), the head the best `head` below it.
3. A skeleton without a match for every body in `REQUIRED` is refused with one line naming what is missing.
"""

from __future__ import annotations

import difflib
import itertools
import re
from collections.abc import Sequence

import numpy as np

from physhsi.errors import DataError

_LEGS = {"thigh": "UpLeg", "shin": "Leg", "foot": "Foot"}
_ARMS = {"upper_arm": "Arm", "lower_arm": "ForeArm", "hand": "Hand"}


def _sided(pelvis: str, torso: str, head: str, limbs: dict[str, str]) -> dict[str, str]:
    out = {"pelvis": pelvis, "torso": torso, "head": head}
    for side, prefix in (("left", "Left"), ("right", "Right")):
        out.update({f"{side}_{body}": prefix + joint for body, joint in limbs.items()})
    return out


MIXAMO = _sided("Hips", "Spine2", "Head", {**_ARMS, **_LEGS})
PLAIN = _sided("Hips", "Spine", "Head", {**_ARMS, **_LEGS})
CMU_CGSPEED = _sided("Hips", "Spine1", "Head", {**_ARMS, **_LEGS})
CMU_ACCLAIM = _sided(
    "Hips", "Chest2", "Head",
    {"upper_arm": "Shoulder", "lower_arm": "Elbow", "hand": "Wrist", "thigh": "Hip", "shin": "Knee",
     "foot": "Ankle"},
)  # fmt: skip
# Tried in this order: Mixamo has every cgspeed name too, so it must come first (it needs Spine2).
PRESETS: dict[str, dict[str, str]] = {
    "mixamo": MIXAMO,
    "cmu": CMU_CGSPEED,
    "cmu_acclaim": CMU_ACCLAIM,
    "plain": PLAIN,
}
REQUIRED = (
    "pelvis", "torso", "left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin", "right_foot",
    "left_upper_arm", "left_lower_arm", "right_upper_arm", "right_lower_arm",
)  # fmt: skip
# Per-body name synonyms, best first (the key of a joint name once side tokens are removed).
SYNONYMS: dict[str, tuple[str, ...]] = {
    "pelvis": ("hips", "pelvis", "hip", "root", "cog"),
    "torso": ("spine2", "chest", "spine1", "upperchest", "chest2", "spine", "torso", "thorax", "abdomen"),
    "head": ("head", "skull"),
    "upper_arm": ("arm", "upperarm", "uparm", "shoulder", "shldr", "humerus"),
    "lower_arm": ("forearm", "lowerarm", "elbow", "lowarm", "radius"),
    "hand": ("hand", "wrist"),
    "thigh": ("upleg", "thigh", "upperleg", "hip", "femur"),
    "shin": ("leg", "shin", "lowerleg", "knee", "calf", "lowleg", "tibia"),
    "foot": ("foot", "ankle"),
}
MIN_SCORE = 0.6  # name similarity below which a joint is no candidate
_NOISE = {"mixamorig", "bip", "bip01", "def", "jnt", "joint", "bone", "mch", "org", "b", "j"}


def strip_namespace(name: str) -> str:
    """Returns `name` without a `prefix:` namespace or a glued `mixamorig` prefix (`mixamorig:Hips` -> `Hips`)."""
    base = name.rsplit(":", 1)[-1]
    return re.sub(r"^mixamorig[_\-.]?", "", base, flags=re.IGNORECASE) or base


def tokens(name: str) -> list[str]:
    """Returns the lowercase word tokens of a joint name (camelCase, separators, digit runs split)."""
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", strip_namespace(name))
    spaced = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", spaced)
    return [t.lower() for t in re.findall(r"[A-Za-z]+|\d+", spaced)]


def name_side(name: str) -> str | None:
    """Returns 'left', 'right' or None from the side tokens of a joint name."""
    toks = tokens(name)
    if "left" in toks or "l" in toks:
        return "left"
    if "right" in toks or "r" in toks:
        return "right"
    return None


def name_key(name: str) -> str:
    """Returns the joint name without side and rig-noise tokens, e.g. 'LeftUpLeg' -> 'upleg', 'Spine1' -> 'spine1'."""
    toks = [t for t in tokens(name) if t not in ("left", "l", "right", "r") and t not in _NOISE]
    while toks and toks[0].isdigit():  # 'Bip01 Spine' leaves a leading '01'
        toks = toks[1:]
    return "".join(toks)


def similarity(name: str, body: str) -> float:
    """Returns how well joint `name` matches our body kind `body` (a SYNONYMS key), 0..1."""
    key = name_key(name)
    syns = SYNONYMS[body]
    best = 0.0
    for rank, syn in enumerate(syns):
        best = max(best, difflib.SequenceMatcher(None, key, syn).ratio() * (1.0 - 0.02 * rank))
    return best


def preset_for(
    names: Sequence[str], parents: Sequence[int] | None = None
) -> tuple[str, dict[str, str]] | None:
    """Returns (preset name, mapping to the file's own joint names) of the first preset that fits, or None.

    With `parents` (the hierarchy, parents[j] < j, root -1) the torso becomes the upper arms' deepest
    common ancestor when that is a joint between the pelvis and the head other than the preset's: a
    `plain` rig whose `Spine` sits on the hips with a chest above it maps its torso to the chest.
    """
    stripped: dict[str, str] = {}
    for n in names:
        stripped.setdefault(strip_namespace(n), n)
    for label, preset in PRESETS.items():
        if all(j in stripped for j in preset.values()):
            mapping = {body: stripped[j] for body, j in preset.items()}
            return label, mapping if parents is None else _chest_torso(mapping, names, parents)
    return None


def _chest_torso(mapping: dict[str, str], names: Sequence[str], parents: Sequence[int]) -> dict[str, str]:
    """Returns `mapping` with its torso moved to the arms' common ancestor when that joint is a strict
    descendant of the pelvis and the head (if mapped) descends from it; else `mapping` unchanged."""
    chest = _common_ancestor(parents, names, mapping.get("left_upper_arm"), mapping.get("right_upper_arm"))
    pelvis = names.index(mapping["pelvis"])
    if chest is None or not _descendant(parents, chest, pelvis):
        return mapping
    if "head" in mapping and not _descendant(parents, names.index(mapping["head"]), chest):
        return mapping
    return {**mapping, "torso": names[chest]}


def _descendant(parents: Sequence[int], child: int, ancestor: int) -> bool:
    """Returns True when `ancestor` is a strict ancestor of `child`."""
    j = parents[child]
    while j >= 0:
        if j == ancestor:
            return True
        j = parents[j]
    return False


def _best_chain(
    parents: Sequence[int], cands: list[list[tuple[float, int]]], root: int | None
) -> list[int | None]:
    """Returns one joint per chain link (None where no candidate fits) maximising the summed score, each
    link a descendant of the previous (the first of `root` when given); `cands` per link: (score, joint)."""
    options = [[*c[:6], (0.0, -1)] for c in cands]  # -1 = leave this link unmapped
    best: tuple[float, list[int | None]] = (-1.0, [None] * len(cands))
    for combo in itertools.product(*options):
        prev, total, ok = root, 0.0, True
        for score, j in combo:
            if j < 0:
                continue
            if prev is not None and not _descendant(parents, j, prev):
                ok = False
                break
            prev, total = j, total + score
        if ok and total > best[0]:
            best = (total, [j if j >= 0 else None for _, j in combo])
    return best[1]


def _sides(names: Sequence[str], rest: np.ndarray) -> list[str | None]:
    """Returns each joint's side: from its name, else from the sign of its rest x (left = +x, CMU-like)."""
    out: list[str | None] = []
    for j, n in enumerate(names):
        side = name_side(n)
        if side is None and abs(rest[j, 0] - rest[0, 0]) > 0.02 * np.ptp(rest[:, 1]):
            side = "left" if rest[j, 0] > rest[0, 0] else "right"
        out.append(side)
    return out


def auto_mapping(names: Sequence[str], parents: Sequence[int], rest: np.ndarray) -> dict[str, str]:
    """Returns {our body: joint name} matched by name similarity and hierarchy (see the module docstring).

    `rest` [J, 3] are rest joint positions in the file's frame (y up); only the sign of x is used, for
    joints whose names carry no side. Bodies without a candidate are left out (see `missing_bodies`).
    """
    sides = _sides(names, rest)
    key_side = [name_side(n) for n in names]

    def cands(kind: str, side: str | None) -> list[tuple[float, int]]:
        out = []
        for j, n in enumerate(names):
            central = key_side[j] is None
            if (side is None and not central) or (side is not None and sides[j] != side):
                continue
            s = similarity(n, kind)
            if s >= MIN_SCORE:
                out.append((s, j))
        return sorted(out, reverse=True)

    mapping: dict[str, str] = {}
    pelvis_c = cands("pelvis", None)
    pelvis = pelvis_c[0][1] if pelvis_c else 0
    mapping["pelvis"] = names[pelvis]
    for side in ("left", "right"):
        for chain in (("thigh", "shin", "foot"), ("upper_arm", "lower_arm", "hand")):
            picked = _best_chain(parents, [cands(k, side) for k in chain], pelvis)
            for kind, j in zip(chain, picked, strict=True):
                if j is not None:
                    mapping[f"{side}_{kind}"] = names[j]
    # Our torso is the chest the arms hang from: the arms' common ancestor beats a name guess
    # (spine_01 / spine_03 or Spine / Spine1 / Spine2 differ between rigs).
    torso = _common_ancestor(parents, names, mapping.get("left_upper_arm"), mapping.get("right_upper_arm"))
    if torso is None or torso == pelvis or not _descendant(parents, torso, pelvis):
        picked_torso = _best_chain(parents, [cands("torso", None)], pelvis)[0]
        torso = picked_torso
    if torso is not None:
        mapping["torso"] = names[torso]
        head = _best_chain(parents, [cands("head", None)], torso)[0]
        if head is not None:
            mapping["head"] = names[head]
    return mapping


def _common_ancestor(
    parents: Sequence[int], names: Sequence[str], a: str | None, b: str | None
) -> int | None:
    """Returns the deepest common strict ancestor of joints named `a` and `b`, or None if either is None."""
    if a is None or b is None:
        return None
    ia, ib = names.index(a), names.index(b)
    up_a = set()
    j = parents[ia]
    while j >= 0:
        up_a.add(j)
        j = parents[j]
    j = parents[ib]
    while j >= 0 and j not in up_a:
        j = parents[j]
    return j if j >= 0 else None


def missing_bodies(mapping: dict[str, str]) -> list[str]:
    """Returns the REQUIRED bodies `mapping` does not map (or maps to a joint another body already uses)."""
    seen: dict[str, str] = {}
    missing = []
    for body in REQUIRED:
        j = mapping.get(body)
        if j is None or j in seen:
            missing.append(body)
        else:
            seen[j] = body
    return missing


def choose_mapping(
    names: Sequence[str], parents: Sequence[int], rest: np.ndarray, where: str
) -> tuple[str, dict[str, str]]:
    """Returns (how it was chosen: a preset name or 'auto', mapping); DataError naming `where` and the
    bodies that cannot be matched when the skeleton cannot map to ours."""
    found = preset_for(names, parents)
    if found is not None:
        return found
    mapping = auto_mapping(names, parents, rest)
    missing = missing_bodies(mapping)
    if missing:
        shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        raise DataError(
            f"{where}: cannot map this skeleton ({len(names)} joints: {shown}) to our bodies: no joint "
            f"for {', '.join(missing)}; pass --mapping FILE"
        )
    return "auto", mapping


def describe(how: str, mapping: dict[str, str]) -> str:
    """Returns the one-line report of a chosen mapping, e.g. 'mapping preset mixamo: pelvis=Hips, ...'."""
    label = f"preset {how}" if how in PRESETS else how
    return f"mapping {label}: " + ", ".join(f"{b}={j}" for b, j in mapping.items())

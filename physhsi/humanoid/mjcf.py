"""MJCF generation for the AMP humanoid and the scenes it acts in, built from `physhsi.humanoid.constants`.

The humanoid is the first body of every model (root free joint `root`, then 28 hinges in DoF order), so
qpos[0:35] / qvel[0:34] always hold its state. Actuator i is a position servo on DoF i with
kp = KP[i], kv = KD[i], force limit = TORQUE_LIMIT[i] and control range = the joint range; the joints have
no passive stiffness or damping (MuJoCo joint `stiffness` would be a spring, not the PD drive).
Physics runs at 1/120 s with the `implicitfast` integrator so the stiff PD damping is integrated
implicitly (explicit Euler is unstable for the light ankles at 120 Hz).
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from physhsi.humanoid import constants

TIMESTEP = 1.0 / 120.0
FRICTION = "1 0.005 0.0001"  # sliding friction 1 as the AMP setups; small torsional / rolling terms
_GEOM_COMMON = f'condim="3" friction="{FRICTION}"'
TRACK_CAMERA = "track"
MARKER_PREFIX = "marker_"


def _fmt(values: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _geom_xml(g: constants.GeomSpec) -> str:
    shape = f'size="{_fmt(g.size)}"'
    if g.fromto is not None:
        shape += f' fromto="{_fmt(g.fromto)}"'
    else:
        shape += f' pos="{_fmt(g.pos)}"'
    return f'<geom name="{g.name}" type="{g.kind}" {shape} density="{g.density:g}" {_GEOM_COMMON}/>'


def _joint_xml(j: constants.JointSpec) -> list[str]:
    out = []
    lower, upper = constants.DOF_LOWER[j.dofs], constants.DOF_UPPER[j.dofs]
    for k, axis in enumerate(j.axes):
        name = constants.DOF_NAMES[j.dofs.start + k]
        vec = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}[axis]
        out.append(
            f'<joint name="{name}" type="hinge" axis="{vec}" limited="true" range="{lower[k]:.10g} {upper[k]:.10g}"'
            f' armature="{j.armature:g}" stiffness="0" damping="0"/>'
        )
    return out


def _body_xml(index: int, indent: int) -> list[str]:
    name = constants.BODY_NAMES[index]
    pad = "  " * indent
    pos = np.array([0.0, 0.0, constants.ROOT_HEIGHT]) if index == 0 else constants.BODY_OFFSETS[index]
    lines = [f'{pad}<body name="{name}" pos="{_fmt(pos)}">']
    if index == 0:
        lines.append(f'{pad}  <freejoint name="root"/>')
        # A trackcom camera keeps a fixed world offset from the character's centre of mass.
        lines.append(
            f'{pad}  <camera name="{TRACK_CAMERA}" mode="trackcom" pos="0 -6 1.9" xyaxes="1 0 0 0 0.4 1"/>'
        )
    for j in constants.JOINTS:
        if j.body == name:
            lines.extend(f"{pad}  {x}" for x in _joint_xml(j))
    lines.extend(f"{pad}  {_geom_xml(g)}" for g in constants.GEOMS if g.body == name)
    for child in range(constants.NUM_BODIES):
        if constants.PARENTS[child] == index:
            lines.extend(_body_xml(child, indent + 1))
    lines.append(f"{pad}</body>")
    return lines


def humanoid_body_xml() -> str:
    """Returns the `<body name="pelvis">` subtree (root free joint, 28 hinges, geoms) as an MJCF string."""
    return "\n".join(_body_xml(0, 2))


def humanoid_actuator_xml() -> str:
    """Returns the `<actuator>` block: one position servo per DoF, in DoF order."""
    lines = ["  <actuator>"]
    for i, name in enumerate(constants.DOF_NAMES):
        lines.append(
            f'    <position name="{name}" joint="{name}" kp="{constants.KP[i]:g}" kv="{constants.KD[i]:g}" ctrllimited="true"'
            f' ctrlrange="{constants.DOF_LOWER[i]:.10g} {constants.DOF_UPPER[i]:.10g}" forcelimited="true"'
            f' forcerange="{-constants.TORQUE_LIMIT[i]:g} {constants.TORQUE_LIMIT[i]:g}"/>'
        )
    lines.append("  </actuator>")
    return "\n".join(lines)


def _marker_xml(k: int) -> str:
    rgba = ("0.1 0.9 0.2 0.6", "0.9 0.2 0.9 0.6")[k % 2]
    return (
        f'    <body name="{MARKER_PREFIX}{k}" mocap="true" pos="0 0 -1">'
        f'<geom type="sphere" size="0.06" rgba="{rgba}" contype="0" conaffinity="0" group="1"/></body>'
    )


def scene_xml(
    object_xml: str = "",
    *,
    asset_xml: str = "",
    extra_worldbody: str = "",
    num_markers: int = 2,
    timestep: float = TIMESTEP,
    model_name: str = "physhsi_scene",
) -> str:
    """Returns a complete MJCF model string: floor, light, humanoid, markers and the given extra bodies.

    `object_xml` is any worldbody-level `<body>` string (e.g. `SceneObject.mjcf_body(name)`); `asset_xml`
    holds extra `<asset>` children (meshes, whose file bytes go to `compile_model(..., assets=)`).
    `num_markers` mocap spheres named `marker_0..` (no collision) mark targets for rendering.
    """
    markers = "\n".join(_marker_xml(k) for k in range(num_markers))
    return f"""<mujoco model="{model_name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:.9g}" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".35 .4 .45" rgb2=".25 .3 .35" width="256"
      height="256"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
{asset_xml}
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true" diffuse=".7 .7 .7"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" {_GEOM_COMMON}/>
{humanoid_body_xml()}
{markers}
{object_xml}
{extra_worldbody}
  </worldbody>
{humanoid_actuator_xml()}
</mujoco>
"""


def compile_model(xml: str, assets: Mapping[str, bytes] | None = None) -> mujoco.MjModel:
    """Returns the compiled MjModel of `xml` (with optional in-memory asset files)."""
    return mujoco.MjModel.from_xml_string(xml, dict(assets or {}))


def humanoid_model() -> mujoco.MjModel:
    """Returns a freshly compiled humanoid-on-a-floor model (no object)."""
    return compile_model(scene_xml(num_markers=0))

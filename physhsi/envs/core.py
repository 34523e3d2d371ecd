"""`EnvCore`: one simulated scene (humanoid + object) with resets, PD stepping and perturbations.

Every core owns private MjModel/MjData copies ("slots") of the shared compiled templates, created lazily
the first time a reset draws that template; later resets only rescale and move the object in place, so
no reset recompiles a model. Default reset (paper section 6): standing pose at the origin with a random
yaw, the object 1-10 m away in a random direction with a uniform random yaw and a random scale
(0.8-1.2, carry box 0.5-1.5). A `reset_state_sampler` (the motion library's reference states) replaces the
character state with probability `cfg.env.rsi_prob`. Every reset ends with `mj_forward`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from physhsi import geometry as geo
from physhsi.config import Config
from physhsi.envs.object_rescale import ObjectScaler
from physhsi.envs.perturb import PerturbConfig, draw_schedule, launch_projectile, park_projectiles
from physhsi.envs.raw_batch import RawBatch
from physhsi.envs.scene_model import SceneTemplate, object_bbox
from physhsi.envs.tasks import TaskSpec, episode_steps
from physhsi.errors import DataError
from physhsi.humanoid import constants
from physhsi.motion.library import CharacterState
from physhsi.scene.objects import HIP_ABOVE_SURFACE, TASK_TARGET_FIELDS

CLEARANCE = 0.6  # m, minimum horizontal gap between the root and the object's bounding circle at reset
PENETRATION_TOL = 0.02  # m, deepest character-object contact a re-seated reference start may have
RESEAT_LIFTS = (0.0, 0.02, 0.04, 0.06)  # m, lifts tried before a penetrating reference start is rejected


@dataclass(frozen=True)
class ReferenceState(CharacterState):
    """A character (+ optional object) state to start an episode from (world frame, m, rad, s).

    The character fields are those of one `CharacterState` (root_pos [3] ... dof_vel [28]); root_angvel
    is world frame. obj_pos/obj_quat place the object frame origin (None = random placement);
    amp_history [H-1, 114] are the state features of the preceding frames, oldest first (None = repeat
    the first state). anchor [3] is the world position of the clip object's contact surface point (the
    seat or mattress point under the hips); when given, the env's own object is placed so that ITS
    surface point lies under the same spot and the character is shifted vertically to its real height.
    obj_bearing, when given (and obj_pos is None), fixes the direction of the otherwise random placement.
    """

    obj_pos: np.ndarray | None = None
    obj_quat: np.ndarray | None = None
    amp_history: np.ndarray | None = None
    anchor: np.ndarray | None = None
    obj_bearing: float | None = None  # world yaw (rad) from the root to a randomly placed object
    frame: int = -1  # global frame index in the motion library it came from (-1 = none; tracking term)


ResetStateSampler = Callable[[np.random.Generator], ReferenceState]


# Episodes start their MuJoCo clock here, not at 0: MuJoCo's instability reset sets time to 0, so a reset
# shows as the clock running backwards (`step`), even one in the very first substep of an episode.
EPISODE_START_TIME = 1.0  # s


@dataclass
class _Slot:
    template: SceneTemplate
    model: mujoco.MjModel
    data: mujoco.MjData
    scaler: ObjectScaler


def _targets(task: TaskSpec, template: SceneTemplate, scale: float) -> np.ndarray:
    """Returns the object-frame task targets [2, 3] at `scale` (carry targets are set at placement)."""
    out = np.zeros((2, 3))
    t = template.obj.targets.scaled(scale)
    missing = t.missing(task.objects)
    if missing:
        fields = ", ".join(f"'targets.{name}'" for name in missing)
        raise DataError(f"object {template.obj.name!r}: {fields} missing for the {task.objects} task")
    for k, name in enumerate(TASK_TARGET_FIELDS.get(task.objects, ())):  # sit: [sit]; lie: [hip, head]
        out[k] = getattr(t, name)
    return out


class EnvCore:
    """One environment instance. Not thread-safe; the vector env owns one per env index."""

    def __init__(
        self,
        task: TaskSpec,
        templates: Sequence[SceneTemplate],
        cfg: Config,
        seed: int,
        perturb: PerturbConfig | None = None,
        reset_state_sampler: ResetStateSampler | None = None,
    ) -> None:
        self.task, self.templates, self.cfg = task, list(templates), cfg
        self.perturb_cfg = perturb or PerturbConfig()
        self.sampler = reset_state_sampler
        self.rng = np.random.default_rng(seed)
        self.substeps = cfg.substeps
        self.max_steps = episode_steps(task, cfg)
        self._slots: dict[int, _Slot] = {}
        self.slot: _Slot | None = None
        self.obj_targets_local = np.zeros((2, 3))
        self.targets_world = np.zeros((2, 3))
        self.bbox = (np.zeros(3), np.zeros(3))
        self.amp_history: np.ndarray | None = None
        self.schedule = draw_schedule(self.perturb_cfg, self.max_steps, self.rng)
        self.rejected_starts = 0  # reference starts that penetrated the object even when lifted
        self.ref_frame = -1  # library frame the episode started from (-1 = default start)

    # -- slots ------------------------------------------------------------------------------------------
    def _get_slot(self, k: int) -> _Slot:
        if k not in self._slots:
            tpl = self.templates[k]
            model = tpl.private_model()
            self._slots[k] = _Slot(
                tpl, model, mujoco.MjData(model), ObjectScaler(model, tpl.layout.object_body)
            )
        return self._slots[k]

    @property
    def scene(self) -> _Slot:
        """Returns the active slot (template, private model, data, scaler); reset() first."""
        assert self.slot is not None, "reset() first"
        return self.slot

    @property
    def model(self) -> mujoco.MjModel:
        """Returns the active private model."""
        assert self.slot is not None, "reset() first"
        return self.slot.model

    @property
    def data(self) -> mujoco.MjData:
        """Returns the active MjData."""
        assert self.slot is not None, "reset() first"
        return self.slot.data

    # -- reset ------------------------------------------------------------------------------------------
    def reset(self, use_rsi: bool | None = None) -> None:
        """Starts a new episode (template, scale, placement, character state) and runs mj_forward."""
        rng = self.rng
        self.slot = slot = self._get_slot(int(rng.integers(len(self.templates))))
        lo_s, hi_s = self.cfg.scene.box_scale if self.task.free_object else self.cfg.scene.object_scale
        scale = 1.0 if self.task.vary_mass else float(rng.uniform(lo_s, hi_s))
        mass = float(rng.uniform(*self.cfg.task.box_mass_range)) if self.task.vary_mass else None
        slot.scaler.apply(scale, mass)
        mujoco.mj_resetData(slot.model, slot.data)
        slot.data.time = EPISODE_START_TIME
        if self.task.free_object:
            mujoco.mj_setConst(slot.model, slot.data)  # mass changed: refresh derived constants
        self.bbox = object_bbox(slot.template.obj, scale)
        self.obj_targets_local = _targets(self.task, slot.template, scale)
        if use_rsi is None:
            use_rsi = self.sampler is not None and rng.random() < self.cfg.env.rsi_prob
        ref = self.sampler(rng) if (use_rsi and self.sampler is not None) else None
        self._set_character(ref)
        if (
            ref is not None
            and ref.anchor is not None
            and ref.obj_pos is not None
            and not self.task.free_object
        ):
            if not self._reseat(ref):
                self.rejected_starts += 1
                ref = None
                self._set_character(None)
                self._place_object_randomly(center=np.asarray(slot.data.qpos[0:3]))
        elif ref is not None and ref.obj_pos is not None:
            quat = ref.obj_quat if ref.obj_quat is not None else geo.quat_identity()
            self._place_object(np.asarray(ref.obj_pos, float), np.asarray(quat, float))
        else:
            bearing = None if ref is None else ref.obj_bearing
            self._place_object_randomly(center=np.asarray(slot.data.qpos[0:3]), bearing=bearing)
        self.amp_history = None if ref is None else ref.amp_history
        self.ref_frame = -1 if ref is None else ref.frame
        if self.task.free_object:
            self._place_box_target()
        self._update_targets()
        if slot.template.num_projectiles:
            park_projectiles(slot.model, slot.data, slot.template.layout)
        self.schedule = draw_schedule(self.perturb_cfg, self.max_steps, rng)
        mujoco.mj_forward(slot.model, slot.data)

    def _set_character(self, ref: ReferenceState | None) -> None:
        d = self.data
        if ref is None:
            yaw = self.rng.uniform(-np.pi, np.pi)
            d.qpos[0:3] = [0.0, 0.0, constants.ROOT_HEIGHT]
            d.qpos[3:7] = geo.yaw_quat(np.array(yaw))
            d.qpos[constants.DOF_QPOS] = 0.0
            d.qvel[: constants.HUMANOID_NV] = 0.0
            return
        q = geo.quat_normalize(np.asarray(ref.root_quat, float))
        d.qpos[0:3], d.qpos[3:7] = ref.root_pos, q
        d.qpos[constants.DOF_QPOS] = ref.dof_pos
        d.qvel[0:3] = ref.root_linvel
        d.qvel[3:6] = geo.quat_rotate_inv(q, np.asarray(ref.root_angvel, float))  # free joint: local frame
        d.qvel[constants.DOF_QVEL] = ref.dof_vel

    def _reseat(self, ref: ReferenceState) -> bool:
        """Places the env's object under the clip's contact anchor and lifts the character onto its real
        surface; returns False when every lift in RESEAT_LIFTS still penetrates the object."""
        assert ref.anchor is not None and ref.obj_pos is not None
        quat = geo.quat_normalize(
            np.asarray(ref.obj_quat if ref.obj_quat is not None else geo.quat_identity())
        )
        surface_local = self.obj_targets_local[0] - np.array([0.0, 0.0, HIP_ABOVE_SURFACE])
        offset = geo.quat_rotate(quat, surface_local)
        anchor = np.asarray(ref.anchor, float)
        self._place_object(np.array([anchor[0] - offset[0], anchor[1] - offset[1], 0.0]), quat)
        base_z = float(ref.root_pos[2]) + offset[2] - anchor[2]
        for lift in RESEAT_LIFTS:
            self.data.qpos[2] = base_z + lift
            mujoco.mj_forward(self.model, self.data)
            if self.object_penetration() <= PENETRATION_TOL:
                return True
        return False

    def object_penetration(self) -> float:
        """Returns the deepest penetration (m, >= 0) between any character geom and the object (after
        mj_forward or mj_step)."""
        m, d = self.model, self.data
        obj = self.slot.template.layout.object_body  # type: ignore[union-attr]
        if d.ncon == 0:
            return 0.0
        con = d.contact
        b1, b2 = m.geom_bodyid[con.geom1], m.geom_bodyid[con.geom2]
        human1, human2 = (b1 >= 1) & (b1 <= constants.NUM_BODIES), (b2 >= 1) & (b2 <= constants.NUM_BODIES)
        pair = (human1 & (b2 == obj)) | (human2 & (b1 == obj))
        return float(max(0.0, -con.dist[pair].min())) if pair.any() else 0.0

    def _place_object(self, pos: np.ndarray, quat: np.ndarray) -> None:
        lay, m, d = self.slot.template.layout, self.model, self.data  # type: ignore[union-attr]
        if lay.object_qpos >= 0:
            d.qpos[lay.object_qpos : lay.object_qpos + 3] = pos
            d.qpos[lay.object_qpos + 3 : lay.object_qpos + 7] = geo.quat_normalize(quat)
            d.qvel[lay.object_dof : lay.object_dof + 6] = 0.0
        else:
            m.body_pos[lay.object_body] = pos
            m.body_quat[lay.object_body] = geo.quat_normalize(quat)

    def _place_object_randomly(
        self, center: np.ndarray, dist: tuple[float, float] | None = None, bearing: float | None = None
    ) -> None:
        lo, hi = self.bbox
        radius = float(
            np.max(np.linalg.norm(np.stack([lo[:2], hi[:2], [lo[0], hi[1]], [hi[0], lo[1]]]), axis=1))
        )
        dmin, dmax = dist or (self.cfg.env.min_object_distance, self.cfg.env.max_object_distance)
        r = max(float(self.rng.uniform(dmin, dmax)), radius + CLEARANCE)
        ang, yaw = self.rng.uniform(-np.pi, np.pi, size=2)  # both drawn always: same random stream
        ang = ang if bearing is None else bearing
        pos = np.array([center[0] + r * np.cos(ang), center[1] + r * np.sin(ang), 0.0])
        self._place_object(pos, geo.yaw_quat(np.array(yaw)))

    def _place_box_target(self) -> None:
        """Carry: a target for the box centre on the floor, 1-10 m from the box in a random direction."""
        lay = self.slot.template.layout  # type: ignore[union-attr]
        box = self.data.qpos[lay.object_qpos : lay.object_qpos + 3]
        r = self.rng.uniform(self.cfg.env.min_object_distance, self.cfg.env.max_object_distance)
        ang = self.rng.uniform(-np.pi, np.pi)
        rest_z = 0.5 * (self.bbox[1][2] - self.bbox[0][2])
        self.targets_world[0] = [box[0] + r * np.cos(ang), box[1] + r * np.sin(ang), rest_z]

    def _update_targets(self) -> None:
        """Maps object-frame targets to the world (static objects) and moves the render markers."""
        slot = self.slot
        assert slot is not None
        if not self.task.free_object:
            lay, m = slot.template.layout, slot.model
            pos, quat = m.body_pos[lay.object_body], m.body_quat[lay.object_body]
            self.targets_world[:] = pos + geo.quat_rotate(quat, self.obj_targets_local)
        for k, mocap in enumerate(slot.template.layout.marker_mocap):
            used = k < self.task.num_targets
            slot.data.mocap_pos[mocap] = self.targets_world[k] if used else [0.0, 0.0, -5.0]

    # -- step -------------------------------------------------------------------------------------------
    # The vector env steps every core's MjData itself (batched control writes and gathers, `batch_io`);
    # a core only runs its scheduled perturbations.
    def perturb(self, elapsed: int) -> bool:
        """Launches the projectiles due at control step `elapsed` and moves the object when scheduled;
        returns True when the object moved (its episode constants changed)."""
        sch, slot = self.schedule, self.slot
        assert slot is not None
        while sch.next_launch < len(sch.launch_steps) and sch.launch_steps[sch.next_launch] <= elapsed:
            launch_projectile(
                slot.model, slot.data, slot.template.layout, sch.next_launch, self.perturb_cfg, self.rng
            )
            sch.next_launch += 1
        if sch.move_step == elapsed:
            self._move_object()
            return True
        return False

    def _move_object(self) -> None:
        """Teleports the object (and the carry target with it) by a random offset and yaw."""
        slot = self.slot
        assert slot is not None
        lay = slot.template.layout
        old = self.data.xpos[lay.object_body].copy()
        self._place_object_randomly(center=old, dist=self.perturb_cfg.move_object_distance)
        if self.task.free_object:
            self.targets_world[0, :2] += self.data.qpos[lay.object_qpos : lay.object_qpos + 2] - old[:2]
        self._update_targets()
        mujoco.mj_forward(slot.model, self.data)

    # -- batch I/O --------------------------------------------------------------------------------------
    def write_episode(self, raw: RawBatch, i: int) -> None:
        """Writes this episode's constants (targets, bbox) into row `i` of `raw`."""
        raw.targets[i] = self.targets_world
        raw.bbox_lo[i], raw.bbox_hi[i] = self.bbox

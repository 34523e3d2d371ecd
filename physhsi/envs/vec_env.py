"""`VecEnv`: M scene-interaction environments stepped in one process with batched numpy I/O and auto-reset.

Per step it returns everything a `physhsi.fragment.Fragment` needs: observations (after auto-reset),
the discriminator observation of each transition, the task reward, terminated / truncated flags, the
true final observation of finished episodes (for timeout bootstrapping), and finished episodes' returns
and successes. Observation = [114-D state ‖ task goal]; action [M, 28] in [-1, 1] -> PD target
offset + scale * a (rad).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from physhsi import features
from physhsi.config import Config
from physhsi.envs import objects, tasks
from physhsi.envs.batch_io import MjDataViews, finish_step
from physhsi.envs.core import EnvCore, ResetStateSampler
from physhsi.envs.perturb import PerturbConfig
from physhsi.envs.raw_batch import RawBatch
from physhsi.envs.scene_model import SceneTemplate, build_templates
from physhsi.envs.step_kernel import evaluate
from physhsi.envs.tracking import ReferenceTracks
from physhsi.seeding import derive_seed


@dataclass(frozen=True)
class VecStep:
    """One batched step of M envs (float32 unless noted; `Do` = obs dim, `Da` = H * 114).

    obs [M, Do] (first obs of the next episode where an episode ended and auto-reset is on),
    amp_obs [M, Da] (states s_{t-H+2..t+1} of this transition, oldest first), reward [M] task reward,
    terminated [M] bool (failure), truncated [M] bool (time limit), success [M] bool (this step),
    final_obs [M, Do] (the observation reached by this step, before any reset: the bootstrap obs of
    timeouts), episode_return [M] and episode_success [M] (0/1; valid where terminated | truncated, else 0).
    """

    obs: np.ndarray
    amp_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    success: np.ndarray
    final_obs: np.ndarray
    episode_return: np.ndarray
    episode_success: np.ndarray

    @property
    def done(self) -> np.ndarray:
        """Returns terminated | truncated [M] bool."""
        return self.terminated | self.truncated

    @classmethod
    def allocate(
        cls, obs: np.ndarray, reward: np.ndarray, terminated: np.ndarray, success: np.ndarray, amp_dim: int
    ) -> VecStep:
        """Returns the step of these results with final_obs a copy of obs [M, Do] and fresh amp_obs
        [M, amp_dim], truncated, episode_return and episode_success, which the episode bookkeeping
        (`finish_step`) fills in place."""
        m = len(obs)
        return cls(
            obs=obs,
            amp_obs=np.empty((m, amp_dim), np.float32),
            reward=reward,
            terminated=terminated,
            truncated=np.empty(m, bool),
            success=success,
            final_obs=obs.copy(),
            episode_return=np.empty(m, np.float32),
            episode_success=np.empty(m, np.float32),
        )


def _physics(
    pairs: list[tuple[mujoco.MjModel, mujoco.MjData]], rows: range, substeps: int, clock: np.ndarray
) -> None:
    """Runs `substeps` physics steps of the envs `rows`, recording each one's MuJoCo clock before and after
    in clock [2, M] (s). MuJoCo calls only: they release the GIL, so threads may run several rows at once."""
    for i in rows:
        model, data = pairs[i]
        clock[0, i] = data.time
        mujoco.mj_step(model, data, nstep=substeps)
        # mj_step leaves body poses one substep stale; features need poses consistent with qpos.
        mujoco.mj_kinematics(model, data)
        clock[1, i] = data.time


def _take(raw: RawBatch, idx: np.ndarray) -> RawBatch:
    return RawBatch(**{f.name: getattr(raw, f.name)[idx] for f in fields(raw)})


class VecEnv:
    """M environments of one task, each with its own object instance, scale and random stream."""

    def __init__(
        self,
        task: tasks.TaskSpec,
        cfg: Config,
        num_envs: int,
        *,
        seed: int | None = None,
        perturb: PerturbConfig | None = None,
        reset_state_sampler: ResetStateSampler | None = None,
        templates: list[SceneTemplate] | None = None,
        auto_reset: bool = True,
        tracking: ReferenceTracks | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs: must be >= 1, got {num_envs}")
        self.task, self.cfg, self.num_envs, self.auto_reset = task, cfg, num_envs, auto_reset
        self.tracking = tracking  # the clip frames reference starts are rewarded for following, or None
        self.seed = cfg.env.seed if seed is None else seed
        self.perturb = perturb or PerturbConfig()
        self.dt = 1.0 / cfg.env.control_hz
        if templates is None:
            pool = objects.object_pool(task.objects, cfg, self.seed)
            templates = build_templates(
                pool,
                free_object=task.free_object,
                num_projectiles=self.perturb.num_projectiles,
                projectile_mass=self.perturb.projectile_mass,
                timestep=1.0 / cfg.env.sim_hz,
            )
        self.templates = templates
        self.cores = [
            EnvCore(task, templates, cfg, derive_seed(self.seed, "env", i), self.perturb, reset_state_sampler)
            for i in range(num_envs)
        ]
        self.history_len = max(1, cfg.env.amp_history)
        self.obs_dim = features.STATE_DIM + task.goal_dim
        self.amp_dim = self.history_len * features.STATE_DIM
        self.raw = RawBatch.zeros(num_envs)
        self.prev = RawBatch.zeros(num_envs)
        self.history = np.zeros((num_envs, self.history_len, features.STATE_DIM), np.float32)
        self.obs = np.zeros((num_envs, self.obs_dim), np.float32)
        threads = min(cfg.env.physics_threads, num_envs)
        # Physics of M envs on a thread pool (MuJoCo releases the GIL); 1 = the calling thread only.
        self._pool = ThreadPoolExecutor(threads, thread_name_prefix="physics") if threads > 1 else None
        self._chunks = [range(k, num_envs, threads) for k in range(threads)]
        self._views = MjDataViews(num_envs)  # every env's active MjData arrays, for compiled batch I/O
        self._pairs: list[tuple[mujoco.MjModel, mujoco.MjData]] = []  # every env's active (model, data)
        self._clock = np.zeros((2, num_envs))  # MuJoCo time before / after the last step's substeps (s)
        # A step must advance the clock by `substeps` timesteps; MuJoCo's instability reset sets it to 0.
        self._min_advance = (cfg.substeps - 0.5) * self.templates[0].model.opt.timestep
        self._perturbing = self.perturb.num_projectiles > 0 or self.perturb.move_object_prob > 0
        self.diverged = np.zeros(num_envs, bool)  # the last step blew up (MuJoCo reset or non-finite)
        self.returns = np.zeros(num_envs)
        self.succeeded = np.zeros(num_envs, bool)
        self.lifted_ever = np.zeros(num_envs, bool)
        self.ref_frame = np.full(num_envs, -1, np.int64)  # library frame each episode started from

    def seed_env(self, i: int, seed: int) -> None:
        """Re-seeds env `i`'s random stream (resets, placements, perturbations)."""
        self.cores[i].rng = np.random.default_rng(seed)

    def reset(self, use_rsi: bool | None = None) -> np.ndarray:
        """Resets every env and returns the first observations float32 [M, Do] (a copy)."""
        self._reset_envs(np.arange(self.num_envs), use_rsi)
        return self.obs.copy()

    def reset_env(self, i: int, use_rsi: bool | None = None) -> np.ndarray:
        """Resets env `i` only and returns its first observation float32 [Do]."""
        self._reset_envs(np.array([i]), use_rsi)
        return self.obs[i].copy()

    def _reset_envs(self, idx: np.ndarray, use_rsi: bool | None = None) -> None:
        for i in idx:
            core = self.cores[i]
            core.reset(use_rsi)
            self._bind(int(i))
            core.write_episode(self.raw, i)
            self.ref_frame[i] = core.ref_frame
        self.raw.elapsed[idx] = 0
        self._views.gather(self.raw, idx)
        sub = _take(self.raw, idx)
        obs = self._evaluate(sub, sub)[0]  # the step's own observation pass (reward and flags unused)
        self.obs[idx] = obs
        state = obs[:, : features.STATE_DIM]
        for k, i in enumerate(idx):
            self.history[i] = state[k]
            ref = self.cores[i].amp_history
            if ref is not None and self.history_len > 1:
                ref = np.asarray(ref, np.float32)[-(self.history_len - 1) :]
                self.history[i, self.history_len - 1 - len(ref) : self.history_len - 1] = ref
        self.returns[idx] = 0.0
        self.succeeded[idx] = False
        self.lifted_ever[idx] = False

    def gather(self, idx: np.ndarray | None = None) -> None:
        """Re-reads the simulator state of envs `idx` (default all) into `raw`, e.g. after placing a state
        by hand (qpos + mj_forward)."""
        self._views.gather(self.raw, idx)

    def _bind(self, i: int) -> None:
        """Points env `i`'s batch I/O at its core's active slot (a reset may have switched it)."""
        core = self.cores[i]
        lay = core.scene.template.layout
        self._views.set(i, core.data, lay.object_body, lay.object_dof)
        if len(self._pairs) <= i:
            self._pairs.append((core.model, core.data))
        else:
            self._pairs[i] = (core.model, core.data)

    def _evaluate(self, b: RawBatch, prev: RawBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns (obs [M, Do] float32 clipped, task reward [M] float32, success [M], failed [M]: fallen or
        blown up) of the step from `prev` to `b`, in one compiled pass (`step_kernel.evaluate`)."""
        m, cfg = len(b.qpos), self.cfg
        obs, reward = np.empty((m, self.obs_dim), np.float32), np.empty(m, np.float32)
        success, failed = np.empty(m, bool), np.empty(m, bool)
        evaluate(
            self.task.kind, b.qpos, b.qvel, b.body_pos, b.obj_pos, b.obj_quat, b.obj_qvel, b.targets,
            b.bbox_lo, b.bbox_hi, b.elapsed, prev.qpos, prev.obj_pos, prev.obj_quat,
            self.dt, cfg.task.target_speed, cfg.task.progress_weight, cfg.task.success_threshold,
            cfg.env.termination_height, features.FEATURE_LIMIT, obs, reward, success, failed,
        )  # fmt: skip
        return obs, reward, success, failed

    def _advance(self, actions: np.ndarray) -> None:
        """Writes the PD targets, runs perturbations and physics of every env and gathers the new state
        into `raw` (the previous one into `prev`); sets `diverged`."""
        self._views.put_ctrl(actions)  # validates first: a NaN action raises before anything moves
        # The last state becomes `prev` by swapping buffers; the gather below refills every per-step field
        # of `raw`, so only the episode constants and the step count are carried over.
        self.raw, self.prev = self.prev, self.raw
        raw, prev = self.raw, self.prev
        np.copyto(raw.targets, prev.targets)
        np.copyto(raw.bbox_lo, prev.bbox_lo)
        np.copyto(raw.bbox_hi, prev.bbox_hi)
        np.add(prev.elapsed, 1, out=raw.elapsed)
        moved = (
            [i for i, c in enumerate(self.cores) if c.perturb(int(raw.elapsed[i]))]
            if self._perturbing
            else []
        )
        substeps, clock = self.cfg.substeps, self._clock
        if self._pool is None:
            _physics(self._pairs, range(self.num_envs), substeps, clock)
        else:
            list(self._pool.map(lambda rows: _physics(self._pairs, rows, substeps, clock), self._chunks))
        self._views.gather(raw)
        # A blown-up step is garbage: the episode ends as a failure rather than going on from a teleported
        # pose. The clock test costs one comparison; reading MuJoCo's warning counters cost 33 us per env.
        self.diverged = (clock[1] < clock[0] + self._min_advance) | self._views.nonfinite
        for i in moved:
            self.cores[i].write_episode(raw, i)

    def step(self, actions: np.ndarray) -> VecStep:
        """Steps every env one control step with `actions` [M, 28] and auto-resets finished episodes."""
        self._advance(actions)
        raw, cfg = self.raw, self.cfg
        obs, reward, success, terminated = self._evaluate(raw, self.prev)
        state = obs[:, : features.STATE_DIM]
        if self.tracking is not None:
            reward += self.tracking.bonus(cfg.task.tracking_weight, state, self.ref_frame, raw.elapsed)
        terminated |= self.diverged
        if self.task.carries:
            self.lifted_ever |= ~tasks.box_low(raw, cfg)
            terminated |= tasks.box_failure(raw, cfg, self.lifted_ever)
        result = VecStep.allocate(obs, reward, terminated, success, self.amp_dim)
        any_done = finish_step(
            state,
            reward,
            success,
            terminated,
            raw.elapsed,
            self.cores[0].max_steps,
            self.returns,
            self.succeeded,
            self.history,
            result.amp_obs,
            result.truncated,
            result.episode_return,
            result.episode_success,
        )
        self.obs[:] = obs
        if self.auto_reset and any_done:
            done = result.done
            self._reset_envs(np.flatnonzero(done))
            obs[done] = self.obs[done]
        return result

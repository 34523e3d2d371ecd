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

import numpy as np

from physhsi.config import Config
from physhsi.envs import features as F
from physhsi.envs import objects, tasks
from physhsi.envs.batch import RawBatch
from physhsi.envs.core import EnvCore, ResetStateSampler
from physhsi.envs.perturb import PerturbConfig
from physhsi.envs.scene_model import SceneTemplate, build_templates
from physhsi.envs.tracking import ReferenceTracks
from physhsi.humanoid import constants as C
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


def _physics(cores: list[EnvCore]) -> None:
    for core in cores:
        core.physics()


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
        self.obs_dim = F.STATE_DIM + task.goal_dim
        self.amp_dim = self.history_len * F.STATE_DIM
        self.raw = RawBatch.zeros(num_envs)
        self.prev = RawBatch.zeros(num_envs)
        self.history = np.zeros((num_envs, self.history_len, F.STATE_DIM), np.float32)
        self.obs = np.zeros((num_envs, self.obs_dim), np.float32)
        threads = min(cfg.env.physics_threads, num_envs)
        # Physics of M envs on a thread pool (MuJoCo releases the GIL); 1 = the calling thread only.
        self._pool = ThreadPoolExecutor(threads, thread_name_prefix="physics") if threads > 1 else None
        self._chunks = [self.cores[k::threads] for k in range(threads)]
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
            core.write_step(self.raw, i)
            core.write_episode(self.raw, i)
            self.ref_frame[i] = core.ref_frame
        sub = _take(self.raw, idx)
        state = sub.state()
        self.obs[idx] = np.concatenate([state, self.task.goal(sub)], axis=1)
        for k, i in enumerate(idx):
            self.history[i] = state[k]
            ref = self.cores[i].amp_history
            if ref is not None and self.history_len > 1:
                ref = np.asarray(ref, np.float32)[-(self.history_len - 1) :]
                self.history[i, self.history_len - 1 - len(ref) : self.history_len - 1] = ref
        self.returns[idx] = 0.0
        self.succeeded[idx] = False
        self.lifted_ever[idx] = False

    def _targets(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, C.NUM_DOFS):
            raise ValueError(f"action: expected shape [{self.num_envs}, {C.NUM_DOFS}], got {list(a.shape)}")
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise ValueError(f"action: contains NaN or Inf (env indices {np.flatnonzero(bad).tolist()})")
        return C.ACTION_OFFSET + C.ACTION_SCALE * np.clip(a, -1.0, 1.0)

    def step(self, actions: np.ndarray) -> VecStep:
        """Steps every env one control step with `actions` [M, 28] and auto-resets finished episodes."""
        ctrl = self._targets(actions)
        self.raw.copy_into(self.prev)
        if self._pool is None:
            for core, c in zip(self.cores, ctrl, strict=True):
                core.step(c)
        else:
            for core, c in zip(self.cores, ctrl, strict=True):
                core.pre_step(c)
            list(self._pool.map(_physics, self._chunks))
            for core in self.cores:
                core.post_step()
        for i, core in enumerate(self.cores):
            core.write_step(self.raw, i)
            if core.object_moved:
                core.write_episode(self.raw, i)
        raw, cfg = self.raw, self.cfg
        state = np.clip(raw.state(), -F.FEATURE_LIMIT, F.FEATURE_LIMIT)
        goal = np.clip(self.task.goal(raw), -F.FEATURE_LIMIT, F.FEATURE_LIMIT)
        obs = np.concatenate([state, goal], axis=1)
        reward = self.task.reward(self.prev, raw, self.dt, cfg).astype(np.float32)
        if self.tracking is not None:
            reward += self.tracking.bonus(cfg.task.tracking_weight, state, self.ref_frame, raw.elapsed)
        success = self.task.success(raw, cfg)
        diverged = np.array([c.diverged for c in self.cores]) | tasks.exploded(raw)
        terminated = tasks.fallen(raw, cfg) | diverged
        if self.task.carries:
            self.lifted_ever |= ~tasks.box_low(raw, cfg)
            terminated |= tasks.box_failure(raw, cfg, self.lifted_ever)
        truncated = (raw.elapsed >= self.cores[0].max_steps) & ~terminated
        self.history[:, :-1] = self.history[:, 1:]
        self.history[:, -1] = state
        amp_obs = self.history.reshape(self.num_envs, -1).copy()
        self.returns += reward
        self.succeeded |= success
        done = terminated | truncated
        result = VecStep(
            obs=obs,
            amp_obs=amp_obs,
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            success=success,
            final_obs=obs.copy(),
            episode_return=np.where(done, self.returns, 0.0).astype(np.float32),
            episode_success=np.where(done, self.succeeded, False).astype(np.float32),
        )
        self.obs[:] = obs
        if self.auto_reset and done.any():
            self._reset_envs(np.flatnonzero(done))
            obs[done] = self.obs[done]
        return result

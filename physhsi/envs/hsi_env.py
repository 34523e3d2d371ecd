"""`HSIEnv`: the gymnasium interface of one scene-interaction environment (a 1-env `VecEnv`, no auto-reset).

obs = [114-D state ‖ task goal] float32; action = 28 floats in [-1, 1] (PD targets offset + scale * a);
reward = task reward r_G (the style reward comes from the learner's discriminator, using
`info["amp_obs"]`). `info` holds `amp_obs`, `success` (this step), `episode_success` (any step so far),
`elapsed` (control steps) and, at episode end, `episode_return`. render_mode "rgb_array" renders the
`track` camera offscreen (set MUJOCO_GL=osmesa or egl on headless machines).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from physhsi.config import Config
from physhsi.envs.core import EnvCore, ResetStateSampler
from physhsi.envs.perturb import PerturbConfig
from physhsi.envs.render import EnvRenderer
from physhsi.envs.tasks import TaskSpec
from physhsi.envs.vec_env import VecEnv
from physhsi.humanoid import constants


class HSIEnv(gym.Env):
    """Sit / lie / carry with the 28-DoF AMP humanoid in MuJoCo."""

    # gymnasium declares `metadata` as a plain (instance) attribute, so it cannot be a ClassVar here.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        task: TaskSpec,
        cfg: Config,
        *,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        seed: int | None = None,
        perturb: PerturbConfig | None = None,
        reset_state_sampler: ResetStateSampler | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.task, self.cfg, self.render_mode = task, cfg, render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.env.control_hz}
        self.vec = VecEnv(
            task,
            cfg,
            1,
            seed=seed,
            perturb=perturb,
            reset_state_sampler=reset_state_sampler,
            auto_reset=False,
        )
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.vec.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (constants.NUM_DOFS,), np.float32)
        self._renderer = EnvRenderer(width, height)
        self._started = False

    @property
    def core(self) -> EnvCore:
        """Returns the single `EnvCore` (model/data access for tools and tests)."""
        return self.vec.cores[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode; returns (obs [Do] float32, info). options: {"rsi": bool} forces/disables RSI."""
        super().reset(seed=seed)
        if seed is not None:
            self.vec.seed_env(0, int(self.np_random.integers(2**63)))
        use_rsi = None if options is None else options.get("rsi")
        obs = self.vec.reset(use_rsi)[0]
        self._started = True
        return obs, {"amp_obs": self.vec.history.reshape(1, -1)[0].copy(), "elapsed": 0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advances one control step; returns (obs, task reward, terminated, truncated, info)."""
        if not self._started:
            raise RuntimeError("HSIEnv.step() called before reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (constants.NUM_DOFS,):
            raise ValueError(f"action: expected shape [{constants.NUM_DOFS}], got {list(a.shape)}")
        r = self.vec.step(a[None])
        terminated, truncated = bool(r.terminated[0]), bool(r.truncated[0])
        info: dict[str, Any] = {
            "amp_obs": r.amp_obs[0],
            "success": bool(r.success[0]),
            "episode_success": bool(self.vec.succeeded[0]),
            "elapsed": int(self.vec.raw.elapsed[0]),
        }
        if terminated or truncated:
            info["episode_return"] = float(r.episode_return[0])
        return r.obs[0], float(r.reward[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Returns an RGB frame uint8 [H, W, 3] from the tracking camera (None without render_mode)."""
        if self.render_mode is None:
            return None
        core = self.core
        if core.slot is None:
            core.reset()
        return self._renderer.core_frame(core)

    def close(self) -> None:
        """Releases the offscreen renderers."""
        self._renderer.close()

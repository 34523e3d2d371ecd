"""The trajectory fragment: T control steps of M environments from one actor, as numpy arrays.

This is the unit the actors send and the learner trains on. It is deliberately plain data (numpy only) so
the pure learner core, the gRPC codec and the rollout loop all share it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from physhsi.errors import DataError


@dataclass(frozen=True)
class Fragment:
    """T steps x M envs of experience collected with one policy version.

    Shapes (float32 unless noted), T = steps, M = envs, Do = policy obs dim, Da = discriminator obs dim:
      obs            [T+1, M, Do]  policy observations; obs[T] is the observation after the last step
      amp_obs        [T, M, Da]    discriminator observation of transition t (history of state features)
      actions        [T, M, 28]    sampled actions (normalized units)
      logp           [T, M]        behaviour log-probability of `actions` under policy `policy_version`
      task_rewards   [T, M]        goal reward r_G of transition t
      terminations   [T, M] bool   episode ended by failure at t (no bootstrap)
      timeouts       [T, M] bool   episode ended by time limit at t (bootstrap from `timeout_obs`)
      timeout_obs    [K, Do]       true final observations of the K timeouts, in row-major (t, m) order
    When an episode ends at step t, obs[t+1] is already the first observation of the next episode.
    """

    actor_id: str
    incarnation: str
    seq: int
    policy_version: int
    task: str
    obs: np.ndarray
    amp_obs: np.ndarray
    actions: np.ndarray
    logp: np.ndarray
    task_rewards: np.ndarray
    terminations: np.ndarray
    timeouts: np.ndarray
    timeout_obs: np.ndarray
    episode_returns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))  # [E] finished eps
    episode_successes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))  # [E] 0/1

    @property
    def steps(self) -> int:
        """Returns T, the number of control steps."""
        return int(self.actions.shape[0])

    @property
    def num_envs(self) -> int:
        """Returns M, the number of environments."""
        return int(self.actions.shape[1])

    @property
    def num_samples(self) -> int:
        """Returns T * M, the number of transitions."""
        return self.steps * self.num_envs

    def validate(self, obs_dim: int | None = None, amp_dim: int | None = None, action_dim: int = 28) -> None:
        """Raises DataError naming the first field whose shape, dtype or values are wrong."""
        t, m = self.actions.shape[:2] if self.actions.ndim == 3 else (-1, -1)
        do = obs_dim if obs_dim is not None else (self.obs.shape[-1] if self.obs.ndim == 3 else -1)
        da = amp_dim if amp_dim is not None else (self.amp_obs.shape[-1] if self.amp_obs.ndim == 3 else -1)
        k = int(np.count_nonzero(self.timeouts)) if self.timeouts.shape == (t, m) else -1
        expected = {
            "actions": (t, m, action_dim),
            "obs": (t + 1, m, do),
            "amp_obs": (t, m, da),
            "logp": (t, m),
            "task_rewards": (t, m),
            "terminations": (t, m),
            "timeouts": (t, m),
            "timeout_obs": (k, do),
        }
        if t <= 0 or m <= 0:
            raise DataError(
                f"fragment field 'actions': expected shape [T, M, {action_dim}], got {self.actions.shape}"
            )
        for name, shape in expected.items():
            arr = getattr(self, name)
            if tuple(arr.shape) != shape:
                raise DataError(
                    f"fragment field '{name}': expected shape {list(shape)}, got {list(arr.shape)}"
                )
            if arr.dtype == np.bool_:
                continue
            if not np.all(np.isfinite(arr)):
                raise DataError(f"fragment field '{name}': contains NaN or Inf")
        for name in ("terminations", "timeouts"):
            if getattr(self, name).dtype != np.bool_:
                raise DataError(
                    f"fragment field '{name}': expected dtype bool, got {getattr(self, name).dtype}"
                )
        if np.any(self.terminations & self.timeouts):
            raise DataError("fragment fields 'terminations'/'timeouts': a step cannot be both")

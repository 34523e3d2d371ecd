"""The trajectory fragment: T control steps of M environments from one actor, as numpy arrays.

This is the unit the actors send and the learner trains on. It is deliberately plain data (numpy only) so
the pure learner core, the gRPC codec and the rollout loop all share it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physhsi.errors import DataError
from physhsi.humanoid.constants import NUM_DOFS


@dataclass(frozen=True)
class ValueBounds:
    """Largest magnitudes a fragment's values may have (finite is not enough: 3e38 wrecks the normalizers).

    Each bound is inclusive and symmetric around 0 (|x| <= bound) in the field's own units; the service
    sets them from `service.max_abs_*` (docs/deploy.md, "Input limits").
    """

    obs: float = 1e4  # obs and timeout_obs
    amp_obs: float = 1e4
    action: float = 1e2  # normalized action units
    # nats; a sampled 28-D Gaussian action is within +-300 even at std 0.02, but a log-prob recomputed for
    # an action far from the mean (off-policy, tiny std) reaches 1e4 and more, so the bound is loose
    logp: float = 1e6
    reward: float = 1e3  # task_rewards, per step
    episode_return: float = 1e6  # episode_returns, per finished episode
    episode_length: int = 10_000_000  # episode_lengths, control steps

    @classmethod
    def from_service(cls, service: Any) -> ValueBounds:
        """Returns the bounds set by a `ServiceConfig` (its `max_abs_*` fields; duck-typed, no import)."""
        return cls(
            obs=float(service.max_abs_obs),
            amp_obs=float(service.max_abs_amp_obs),
            action=float(service.max_abs_action),
            logp=float(service.max_abs_logp),
            reward=float(service.max_abs_reward),
            episode_return=float(service.max_abs_episode_return),
        )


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
    Finished episodes, E = episodes that ended inside the fragment, in row-major (t, m) order of their end:
      episode_returns   [E]        sum of the goal reward over the whole episode
      episode_successes [E]        1.0 where the episode succeeded, else 0.0
      episode_lengths   [E] int32  control steps of the whole episode (seconds = steps / env.control_hz)
      episode_falls     [E]        1.0 where the episode ended by termination (failure), 0.0 for a timeout
    An episode array may be empty while the others are not (a fragment from an older actor lacks
    lengths/falls); otherwise all four have length E.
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
    episode_lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # [E] control steps
    episode_falls: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))  # [E] 0/1 terminated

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

    def validate(
        self,
        obs_dim: int | None = None,
        amp_dim: int | None = None,
        action_dim: int = NUM_DOFS,
        bounds: ValueBounds | None = None,
    ) -> None:
        """Raises DataError naming the first field whose shape, dtype or values are wrong.

        Values must be finite and within `bounds` (default `ValueBounds()`).
        """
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
        self._check_bounds(bounds or ValueBounds())
        for name in ("terminations", "timeouts"):
            if getattr(self, name).dtype != np.bool_:
                raise DataError(
                    f"fragment field '{name}': expected dtype bool, got {getattr(self, name).dtype}"
                )
        if np.any(self.terminations & self.timeouts):
            raise DataError("fragment fields 'terminations'/'timeouts': a step cannot be both")
        self._validate_episodes(bounds or ValueBounds())

    def _check_bounds(self, bounds: ValueBounds) -> None:
        """Raises DataError naming the first float field with a value beyond its bound in `bounds`."""
        limits = {
            "obs": bounds.obs,
            "timeout_obs": bounds.obs,
            "amp_obs": bounds.amp_obs,
            "actions": bounds.action,
            "logp": bounds.logp,
            "task_rewards": bounds.reward,
        }
        for name, limit in limits.items():
            _check_abs(name, getattr(self, name), limit)

    def _validate_episodes(self, bounds: ValueBounds) -> None:
        """Raises DataError naming the first episode array ([E] each) that is malformed.

        Each must be a finite 1-D vector, empty or as long as the longest of them; `episode_lengths` holds
        integers in [1, bounds.episode_length], `episode_returns` values within +-bounds.episode_return
        and `episode_successes` / `episode_falls` only the values 0 and 1 (they are flags).
        """
        names = ("episode_returns", "episode_successes", "episode_lengths", "episode_falls")
        arrays = {name: np.asarray(getattr(self, name)) for name in names}
        e = max(arr.size for arr in arrays.values())
        for name, arr in arrays.items():
            if arr.ndim != 1 or arr.size not in (0, e):
                raise DataError(
                    f"fragment field '{name}': expected shape [{e}] (or [0]), got {list(arr.shape)}"
                )
            if arr.dtype.kind not in "fiub" or not np.all(np.isfinite(arr)):
                raise DataError(f"fragment field '{name}': expected finite numbers, got dtype {arr.dtype}")
        lengths = arrays["episode_lengths"]
        if lengths.size and (
            lengths.dtype.kind not in "iu" or lengths.min() < 1 or lengths.max() > bounds.episode_length
        ):
            raise DataError(
                f"fragment field 'episode_lengths': expected integers >= 1 and <= {bounds.episode_length}, got "
                f"dtype {lengths.dtype}, range [{lengths.min()}, {lengths.max()}]"
            )
        _check_abs("episode_returns", arrays["episode_returns"], bounds.episode_return)
        for name in ("episode_successes", "episode_falls"):
            if np.any((arrays[name] != 0) & (arrays[name] != 1)):
                raise DataError(f"fragment field '{name}': values must be 0 or 1 (a flag per episode)")


def _check_abs(name: str, arr: np.ndarray, limit: float) -> None:
    """Raises DataError naming `name` when some |arr| exceeds `limit` (the largest offender is reported)."""
    if arr.size == 0:
        return
    worst = float(np.max(np.abs(arr)))
    if worst > limit:
        raise DataError(f"fragment field '{name}': |value| {worst:.4g} exceeds the limit {limit:g}")

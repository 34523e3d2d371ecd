"""The pure rollout loop: step M environments with one batched inference per step and cut T x M fragments.

No Ray, no gRPC: `envs` is anything shaped like `physhsi.envs.vec_env.VecEnv`, `policy` anything with
`act(obs, deterministic, rng)` and a `version`, and fragments go to a `sink` callable. The Ray actor and the
standalone `physhsi actor` process both call `collect_fragment` in a loop, refreshing the policy between
fragments (never inside one, so every fragment is on-policy for exactly one version).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from physhsi.fragment import Fragment
from physhsi.humanoid.constants import NUM_DOFS
from physhsi.interfaces import EnvsLike, PolicyLike, StepLike


@dataclass(frozen=True)
class FragmentMeta:
    """Identity stamped on every fragment of one actor process."""

    actor_id: str
    incarnation: str
    task: str


class _FinishedEpisodes:
    """Collects the statistics of the episodes that end during one fragment, in (t, m) order."""

    def __init__(self, episode_steps: np.ndarray) -> None:
        self.steps = episode_steps  # [M] control steps of each running episode so far (updated in place)
        self.returns: list[np.ndarray] = []
        self.successes: list[np.ndarray] = []
        self.lengths: list[np.ndarray] = []
        self.falls: list[np.ndarray] = []

    def add(self, step: StepLike) -> None:
        """Counts one control step of every env and records the episodes `step` finished."""
        terminated = np.asarray(step.terminated, bool)  # failure; truncated = time limit
        done = terminated | np.asarray(step.truncated, bool)
        self.steps += 1
        if not done.any():  # most steps end no episode: skip four empty [0] slices per step
            return
        self.returns.append(step.episode_return[done])
        self.successes.append(step.episode_success[done])
        self.lengths.append(self.steps[done].copy())
        self.falls.append(terminated[done])
        self.steps[done] = 0

    def arrays(self) -> dict[str, np.ndarray]:
        """Returns the Fragment episode fields: returns/successes/falls [E] float32, lengths [E] int32."""
        parts = {
            "episode_returns": (self.returns, np.float32),
            "episode_successes": (self.successes, np.float32),
            "episode_lengths": (self.lengths, np.int32),
            "episode_falls": (self.falls, np.float32),
        }
        return {
            name: np.concatenate(rows).astype(dtype) if rows else np.zeros(0, dtype)
            for name, (rows, dtype) in parts.items()
        }


class _StepBuffers:
    """The [T, M, ...] arrays of one fragment, allocated once and written in place step by step (no
    per-step list + np.stack); only the sparse timeout rows are gathered per step. Attributes are named
    as the Fragment fields they become (`_STEP_FIELDS`)."""

    def __init__(self, horizon: int, m: int, obs_dim: int) -> None:
        self.obs = np.empty((horizon + 1, m, obs_dim), np.float32)
        self.actions = np.empty((horizon, m, NUM_DOFS), np.float32)
        self.logp = np.empty((horizon, m), np.float32)
        self.task_rewards = np.empty((horizon, m), np.float32)
        self.terminations = np.empty((horizon, m), bool)
        self.timeouts = np.empty((horizon, m), bool)
        self.amp_obs: np.ndarray | None = None  # [T, M, Da], allocated at the first step (Da from the env)
        self.timeout_rows: list[np.ndarray] = []  # [K_t, Do] per step that had timeouts, in (t, m) order

    def record(self, t: int, actions: np.ndarray, logp: np.ndarray, step: StepLike) -> None:
        """Stores control step `t`'s action, its log-prob and the env's result (self.obs[t] is written
        before the step: the env may reuse the array it returned the observation in)."""
        self.actions[t], self.logp[t], self.task_rewards[t] = actions, logp, step.reward
        self.terminations[t], self.timeouts[t] = step.terminated, step.truncated
        if self.amp_obs is None:
            self.amp_obs = np.empty((len(self.logp), *np.shape(step.amp_obs)), np.float32)
        self.amp_obs[t] = step.amp_obs
        if self.timeouts[t].any():
            self.timeout_rows.append(np.asarray(step.final_obs, np.float32)[self.timeouts[t]])

    def fragment(
        self, meta: FragmentMeta, seq: int, version: int, episodes: dict[str, np.ndarray]
    ) -> Fragment:
        """Returns the Fragment of the recorded steps (self.obs[T] must hold the observation after the last)."""
        assert self.amp_obs is not None, "collect_fragment needs horizon >= 1"
        named: dict[str, Any] = {
            **dataclasses.asdict(meta),  # actor_id, incarnation, task
            **{name: getattr(self, name) for name in _STEP_FIELDS},
            **episodes,
        }
        timeout_obs = _rows(self.timeout_rows, self.obs.shape[-1])
        return Fragment(seq=seq, policy_version=version, timeout_obs=timeout_obs, **named)


_STEP_FIELDS = ("obs", "amp_obs", "actions", "logp", "task_rewards", "terminations", "timeouts")


def collect_fragment(
    envs: EnvsLike,
    policy: PolicyLike,
    obs: np.ndarray,
    horizon: int,
    seq: int,
    meta: FragmentMeta,
    rng: np.random.Generator,
    episode_steps: np.ndarray | None = None,
) -> tuple[Fragment, np.ndarray]:
    """Steps `envs` `horizon` times from observations `obs` [M, Do] with `policy`.

    `episode_steps` [M] int: control steps each env's running episode has taken so far; updated in place
    (reset to 0 where an episode ends) so a caller passing the same array to consecutive fragments gets
    whole-episode `episode_lengths`. Without it, lengths count from the start of this fragment.
    Returns (fragment, next_obs [M, Do]); next_obs is where the following fragment starts.
    """
    m = envs.num_envs
    buffers = _StepBuffers(horizon, m, obs.shape[-1])
    episodes = _FinishedEpisodes(np.zeros(m, np.int64) if episode_steps is None else episode_steps)
    for t in range(horizon):
        buffers.obs[t] = obs
        actions, logp = policy.act(obs, deterministic=False, rng=rng)
        step = envs.step(actions)
        buffers.record(t, actions, logp, step)
        episodes.add(step)
        obs = step.obs
    buffers.obs[horizon] = obs
    return buffers.fragment(meta, seq, int(policy.version), episodes.arrays()), obs


def _rows(rows: list[np.ndarray], dim: int) -> np.ndarray:
    """Returns the [K, dim] float32 concatenation of `rows` ([K_i, dim] each; [0, dim] when none)."""
    return np.concatenate(rows).astype(np.float32, copy=False) if rows else np.zeros((0, dim), np.float32)


def rollout_loop(
    envs: EnvsLike,
    get_policy: Callable[[], PolicyLike],
    sink: Callable[[Fragment], None],
    horizon: int,
    meta: FragmentMeta,
    rng: np.random.Generator,
    should_stop: Callable[[], bool],
    max_fragments: int | None = None,
) -> int:
    """Collects fragments into `sink` until `should_stop()` (checked between fragments); returns the count.

    `get_policy()` is called before each fragment and may return a newer policy version.
    """
    obs = envs.reset()
    episode_steps = np.zeros(envs.num_envs, np.int64)  # carried across fragments: whole-episode lengths
    seq = 0
    while not should_stop() and (max_fragments is None or seq < max_fragments):
        fragment, obs = collect_fragment(envs, get_policy(), obs, horizon, seq, meta, rng, episode_steps)
        sink(fragment)
        seq += 1
    return seq

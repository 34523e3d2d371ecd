"""Random but well-formed fragments and paper-size policy arrays, for the transport benchmark and tests."""

from __future__ import annotations

import itertools

import numpy as np

from physhsi.fragment import Fragment
from physhsi.humanoid.constants import NUM_DOFS


def synthetic_fragment(
    rng: np.random.Generator,
    *,
    actor_id: str = "actor-0",
    incarnation: str = "inc-0",
    seq: int = 0,
    policy_version: int = 0,
    steps: int = 32,
    envs: int = 16,
    obs_dim: int = 150,
    amp_dim: int = 228,
    action_dim: int = NUM_DOFS,
    task: str = "sit",
    timeout_prob: float = 0.02,
) -> Fragment:
    """Returns a Fragment of `steps` x `envs` with gaussian float32 data and a few terminations/timeouts."""
    t, m = steps, envs
    ends = rng.random((t, m))
    timeouts = ends < timeout_prob
    terminations = (ends >= timeout_prob) & (ends < 2 * timeout_prob)
    k = int(timeouts.sum())
    done = int(timeouts.sum() + terminations.sum())
    return Fragment(
        actor_id=actor_id,
        incarnation=incarnation,
        seq=seq,
        policy_version=policy_version,
        task=task,
        obs=rng.standard_normal((t + 1, m, obs_dim), dtype=np.float32),
        amp_obs=rng.standard_normal((t, m, amp_dim), dtype=np.float32),
        actions=rng.standard_normal((t, m, action_dim), dtype=np.float32),
        logp=rng.standard_normal((t, m), dtype=np.float32),
        task_rewards=rng.random((t, m), dtype=np.float32),
        terminations=terminations,
        timeouts=timeouts,
        timeout_obs=rng.standard_normal((k, obs_dim), dtype=np.float32),
        episode_returns=rng.random(done, dtype=np.float32),
        episode_successes=(rng.random(done) < 0.5).astype(np.float32),
    )


def mlp_arrays(
    rng: np.random.Generator, obs_dim: int, hidden: tuple[int, ...], out_dim: int
) -> dict[str, np.ndarray]:
    """Returns float32 weights/biases of an MLP obs_dim -> hidden -> out_dim plus obs-normalizer stats."""
    dims = [obs_dim, *hidden, out_dim]
    arrays: dict[str, np.ndarray] = {}
    for i, (a, b) in enumerate(itertools.pairwise(dims)):
        arrays[f"net.{2 * i}.weight"] = (rng.standard_normal((b, a)) / np.sqrt(a)).astype(np.float32)
        arrays[f"net.{2 * i}.bias"] = np.zeros(b, np.float32)
    arrays["obs_norm.mean"] = np.zeros(obs_dim, np.float32)
    arrays["obs_norm.var"] = np.ones(obs_dim, np.float32)
    arrays["obs_norm.count"] = np.zeros((), np.float64)  # every PolicyNet buffer, so actors can load it
    arrays["log_std"] = np.full(out_dim, -2.9, np.float32)
    return arrays

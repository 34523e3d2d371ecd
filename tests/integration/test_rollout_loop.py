"""The pure rollout loop on real MuJoCo environments with a real (random-weight) CPU policy, no Ray."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from actors.rollout import FragmentMeta, collect_fragment, rollout_loop
from physhsi.config import load_config
from physhsi.envs import make_vec_env
from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy, PolicyNet, PolicyState


def _policy(obs_dim: int, version: int, seed: int = 0) -> InferencePolicy:
    torch.manual_seed(seed)
    net = PolicyNet(obs_dim, 28, [16], -2.9)
    return InferencePolicy.from_state(PolicyState.from_module(net, version))


@pytest.fixture(scope="module")
def envs():  # type: ignore[no-untyped-def]
    cfg = load_config("configs/smoke.yaml", ["task.episode_seconds=0.5"])  # 15 steps: timeouts inside T
    return make_vec_env("sit", cfg, 2, seed=3)


def test_fragment_has_the_contract_shapes(envs) -> None:  # type: ignore[no-untyped-def]
    meta = FragmentMeta("a0", "inc", "sit")
    obs = envs.reset()
    frag, nxt = collect_fragment(envs, _policy(envs.obs_dim, 7), obs, 20, 5, meta, np.random.default_rng(0))
    frag.validate(obs_dim=envs.obs_dim, amp_dim=envs.amp_dim)
    assert (frag.seq, frag.policy_version, frag.actor_id, frag.steps, frag.num_envs) == (5, 7, "a0", 20, 2)
    assert np.array_equal(frag.obs[0], obs) and np.array_equal(frag.obs[-1], nxt)
    # 20 steps of 15-step episodes: every env timed out once (unless it fell first) and was reset.
    done = frag.timeouts | frag.terminations
    assert done.sum(axis=0).min() >= 1
    assert frag.timeout_obs.shape[0] == frag.timeouts.sum()
    assert len(frag.episode_returns) == done.sum() == len(frag.episode_successes)
    # lengths in control steps (15-step episodes, counted from the reset); falls mark terminations
    assert len(frag.episode_lengths) == done.sum() and frag.episode_lengths.dtype == np.int32
    assert frag.episode_lengths.min() >= 1 and frag.episode_lengths.max() <= 15
    assert frag.episode_falls.sum() == frag.terminations.sum()
    assert np.array_equal(frag.episode_falls, frag.terminations[done].astype(np.float32))


def test_loop_refreshes_policy_only_between_fragments(envs) -> None:  # type: ignore[no-untyped-def]
    versions = iter([1, 1, 2, 3])
    calls: list[int] = []

    def get_policy() -> InferencePolicy:
        v = next(versions)
        calls.append(v)
        return _policy(envs.obs_dim, v)

    got: list[Fragment] = []
    n = rollout_loop(
        envs,
        get_policy,
        got.append,
        4,
        FragmentMeta("a", "i", "sit"),
        np.random.default_rng(1),
        lambda: False,
        4,
    )
    assert n == 4 and [f.seq for f in got] == [0, 1, 2, 3]
    assert [f.policy_version for f in got] == calls == [1, 1, 2, 3]
    # consecutive fragments chain: each starts where the previous ended
    for a, b in itertools.pairwise(got):
        assert np.array_equal(a.obs[-1], b.obs[0])
    # episode lengths count across fragment boundaries: a 15-step episode timing out in the 4th
    # 4-step fragment is 15 steps long, not 3
    timed_out = np.concatenate([f.episode_lengths[f.episode_falls == 0] for f in got])
    assert len(timed_out) and np.all(timed_out == 15)


def test_same_seed_same_fragment() -> None:
    cfg = load_config("configs/smoke.yaml")
    frags = []
    for _ in range(2):
        e = make_vec_env("sit", cfg, 2, seed=11)
        f, _ = collect_fragment(
            e, _policy(e.obs_dim, 0), e.reset(), 6, 0, FragmentMeta("a", "i", "sit"), np.random.default_rng(4)
        )
        frags.append(f)
    assert np.array_equal(frags[0].obs, frags[1].obs) and np.array_equal(frags[0].actions, frags[1].actions)

"""The actor's hot path (issue 13): preallocated fragment assembly and numpy inference equal the old code.

`collect_fragment` is compared with the list-append + np.stack assembly it replaced, on a scripted
vector env (pure numpy, deterministic, with terminations and timeouts at known steps); `NumpyPolicy`
with the torch `InferencePolicy` it is built from (same rng draws, float32 rounding apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch
from torch import nn

from actors.fast_policy import NumpyPolicy, fast_policy
from actors.rollout import FragmentMeta, _FinishedEpisodes, collect_fragment
from physhsi.errors import DataError
from physhsi.models import InferencePolicy, PolicyNet, PolicyState

M, DO, DA = 3, 4, 5


@dataclass
class _Step:
    obs: np.ndarray
    amp_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray
    episode_return: np.ndarray
    episode_success: np.ndarray


class _ScriptedEnvs:
    """M envs whose outputs are fixed functions of the step count t and the actions (no physics)."""

    num_envs = M

    def __init__(self) -> None:
        self.t = 0

    def reset(self) -> np.ndarray:
        return np.arange(M * DO, dtype=np.float32).reshape(M, DO)

    def step(self, actions: np.ndarray) -> _Step:
        self.t += 1
        t, i = self.t, np.arange(M)
        terminated = (t + i) % 5 == 0
        truncated = ((t + 2 * i) % 3 == 0) & ~terminated
        base = float(t) + actions[:, :1]  # [M, 1]
        return _Step(
            obs=(base + np.arange(DO)).astype(np.float32),
            amp_obs=(base * 2 + np.arange(DA)).astype(np.float32),
            reward=(base[:, 0] * 0.1).astype(np.float32),
            terminated=terminated,
            truncated=truncated,
            final_obs=(base - np.arange(DO)).astype(np.float32),
            episode_return=np.where(terminated | truncated, t + i, 0).astype(np.float32),
            episode_success=((t + i) % 2 == 0).astype(np.float32),
        )


class _Policy:
    version = 3

    def act(
        self, obs: np.ndarray, deterministic: bool = False, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        assert rng is not None
        actions = rng.standard_normal((obs.shape[0], 28), dtype=np.float32) + 0.01 * obs[:, :1]
        return actions, actions.sum(-1)


def _old_collect(
    envs: _ScriptedEnvs, policy: _Policy, obs: np.ndarray, horizon: int, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """The assembly before issue 13: per-step lists, np.stack / np.concatenate at the end."""
    names = ("obs", "actions", "logp", "task_rewards", "terminations", "timeouts", "amp_obs", "timeout_obs")
    rows: dict[str, list[np.ndarray]] = {name: [] for name in names}
    episodes = _OldEpisodes()
    for _ in range(horizon):
        rows["obs"].append(obs)
        actions, logp = policy.act(obs, rng=rng)
        step = envs.step(actions)
        rows["actions"].append(actions)
        rows["logp"].append(logp)
        rows["task_rewards"].append(step.reward)
        rows["terminations"].append(step.terminated)
        rows["timeouts"].append(step.truncated)
        rows["amp_obs"].append(np.asarray(step.amp_obs, np.float32))
        rows["timeout_obs"].append(np.asarray(step.final_obs, np.float32)[step.truncated])
        episodes.add(step)
        obs = step.obs
    rows["obs"].append(obs)
    out = {name: np.stack(rows[name]) for name in names[:-1]}
    out["timeout_obs"] = np.concatenate(rows["timeout_obs"]).reshape(-1, DO)
    return {**out, **episodes.arrays()}


class _OldEpisodes:
    def __init__(self) -> None:
        self.steps = np.zeros(M, np.int64)
        self.rows: list[tuple[np.ndarray, ...]] = []

    def add(self, step: _Step) -> None:
        done = step.terminated | step.truncated
        self.steps += 1
        self.rows.append((step.episode_return[done], step.episode_success[done], self.steps[done].copy(),
                          step.terminated[done]))  # fmt: skip
        self.steps[done] = 0

    def arrays(self) -> dict[str, np.ndarray]:
        cols = [np.concatenate(c) for c in zip(*self.rows, strict=True)]
        return {"episode_returns": cols[0].astype(np.float32), "episode_successes": cols[1].astype(np.float32),
                "episode_lengths": cols[2].astype(np.int32), "episode_falls": cols[3].astype(np.float32)}  # fmt: skip


@pytest.mark.parametrize("horizon", [1, 2, 7, 16])
def test_preallocated_assembly_equals_the_stacked_one(horizon: int) -> None:
    meta = FragmentMeta("a", "i", "sit")
    envs = _ScriptedEnvs()
    frag, nxt = collect_fragment(envs, _Policy(), envs.reset(), horizon, 9, meta, np.random.default_rng(1))
    old_envs = _ScriptedEnvs()
    want = _old_collect(old_envs, _Policy(), old_envs.reset(), horizon, np.random.default_rng(1))
    assert (frag.seq, frag.policy_version, frag.steps, frag.num_envs) == (9, 3, horizon, M)
    for name, arr in want.items():
        got = getattr(frag, name)
        assert got.dtype == arr.dtype and got.shape == arr.shape, name
        assert np.array_equal(got, arr), name
    assert np.array_equal(nxt, frag.obs[-1])
    frag.validate(obs_dim=DO, amp_dim=DA)


def test_no_timeouts_and_no_episode_ends_give_empty_fields() -> None:
    envs = _ScriptedEnvs()  # t = 1: env 0 neither terminates nor times out (1 % 5, 1 % 3)
    frag, _ = collect_fragment(envs, _Policy(), envs.reset(), 1, 0, FragmentMeta("a", "i", "sit"),
                               np.random.default_rng(0))  # fmt: skip
    k = int(frag.timeouts.sum())
    assert frag.timeout_obs.shape == (k, DO) and frag.timeout_obs.dtype == np.float32
    episodes = _FinishedEpisodes(np.zeros(M, np.int64)).arrays()  # no step ended an episode
    dtypes = {"episode_returns": np.float32, "episode_successes": np.float32, "episode_lengths": np.int32,
              "episode_falls": np.float32}  # fmt: skip
    assert {n: (a.shape, a.dtype) for n, a in episodes.items()} == {n: ((0,), d) for n, d in dtypes.items()}


def _torch_policy(hidden: list[int], seed: int) -> InferencePolicy:
    torch.manual_seed(seed)
    net = PolicyNet(DO * 10, 28, hidden, -2.9, init_action=np.linspace(-0.5, 0.5, 28))
    with torch.no_grad():  # a normalizer that has seen data: non-zero mean, non-unit var
        net.obs_norm.mean.uniform_(-1.0, 1.0)
        net.obs_norm.var.uniform_(0.1, 4.0)
    return InferencePolicy.from_state(PolicyState.from_module(net, seed))


@pytest.mark.parametrize("hidden", [[16], [64, 32], [256, 128]])
@pytest.mark.parametrize("deterministic", [False, True])
def test_numpy_policy_equals_torch_inference(hidden: list[int], deterministic: bool) -> None:
    ref = _torch_policy(hidden, seed=len(hidden))
    fast = fast_policy(ref)
    assert isinstance(fast, NumpyPolicy) and (fast.version, fast.obs_dim) == (ref.version, ref.obs_dim)
    obs = 3.0 * np.random.default_rng(2).standard_normal((16, ref.obs_dim), dtype=np.float32)
    obs[0, :5] = 1e3  # beyond the +-5 std normalizer clip
    a_ref, l_ref = ref.act(obs, deterministic, np.random.default_rng(7))
    a_np, l_np = fast.act(obs, deterministic, np.random.default_rng(7))
    assert a_np.dtype == l_np.dtype == np.float32 and a_np.shape == (16, 28) and l_np.shape == (16,)
    np.testing.assert_allclose(a_np, a_ref, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(l_np, l_ref, rtol=1e-5, atol=1e-3)


def test_numpy_policy_checks_the_obs_shape_and_torch_stays_for_other_nets() -> None:
    ref = _torch_policy([16], seed=0)
    with pytest.raises(DataError, match="policy obs"):
        fast_policy(ref).act(np.zeros((2, ref.obs_dim + 1), np.float32))
    ref.net.net[1] = nn.Tanh()  # not a Linear/ReLU stack: numpy would compute a different function
    assert fast_policy(ref) is ref

"""Networks, running normalizers, PolicyState round trip and actor-side inference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from physhsi.errors import DataError
from physhsi.models import (
    NORM_CLAMP,
    NORM_INPUT_LIMIT,
    InferencePolicy,
    Networks,
    PolicyState,
    RunningNorm,
    gaussian_logp,
)


def small_nets(obs_dim: int = 7, amp_dim: int = 5, action_dim: int = 28) -> Networks:
    torch.manual_seed(0)
    return Networks(
        obs_dim,
        amp_dim,
        action_dim,
        policy_hidden=(16, 8),
        value_hidden=(16,),
        disc_hidden=(12, 6),
        action_log_std=-1.0,
    )


def test_running_norm_matches_numpy_over_batches() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(loc=[3.0, -2.0, 0.0], scale=[0.5, 4.0, 1.0], size=(1000, 3))
    norm = RunningNorm(3)
    for chunk in np.array_split(data, [10, 11, 400, 999]):
        norm.update(torch.from_numpy(chunk))
    np.testing.assert_allclose(norm.mean.numpy(), data.mean(0), rtol=1e-10)
    np.testing.assert_allclose(norm.var.numpy(), data.var(0), rtol=1e-10)
    assert norm.count.item() == 1000
    z = norm.normalize(torch.from_numpy(data))
    np.testing.assert_allclose(z.mean(0).numpy(), 0.0, atol=1e-6)
    far = norm.normalize(torch.tensor([[1e6, 0.0, 0.0]], dtype=torch.float64))
    assert far[0, 0].item() == NORM_CLAMP
    back = norm.denormalize(norm.normalize(torch.from_numpy(data[:5]), clip=False))
    np.testing.assert_allclose(back.numpy(), data[:5], rtol=1e-9)


def test_running_norm_moments_stay_bounded_under_extreme_batches() -> None:
    rng = np.random.default_rng(0)
    norm = RunningNorm(2)
    assert norm.update(torch.from_numpy(rng.normal(size=(500, 2)))) == 500
    # 3.4e38 is finite in float32; unclipped it would put the mean at ~1e38 and the variance at inf
    extreme = torch.tensor([[3.4e38, -3.4e38]] * 500, dtype=torch.float32)
    assert norm.update(extreme) == 500
    assert torch.all(norm.mean.abs() <= NORM_INPUT_LIMIT) and torch.all(torch.isfinite(norm.var))
    assert torch.all(norm.var <= NORM_INPUT_LIMIT**2)
    before = (norm.mean.clone(), norm.var.clone(), norm.count.clone())
    nan_rows = torch.tensor([[float("nan"), 1.0], [float("inf"), 0.0]], dtype=torch.float64)
    assert norm.update(nan_rows) == 0  # non-finite rows are skipped, the moments stay as they were
    assert all(torch.equal(a, b) for a, b in zip(before, (norm.mean, norm.var, norm.count), strict=True))
    out = norm.normalize(torch.zeros(1, 2))
    assert torch.all(torch.isfinite(out))


def test_disc_logit_layer_is_uniform_init_and_shapes() -> None:
    nets = small_nets()
    w = nets.disc_logit_layer().weight
    assert w.shape == (1, 6) and torch.all(w.abs() <= 1.0) and w.abs().max() > 0.1
    assert torch.all(nets.disc_logit_layer().bias == 0)
    x = torch.randn(4, 7)
    assert nets.policy(x).shape == (4, 28)
    assert nets.value(x).shape == (4,)
    assert nets.disc_logits(torch.randn(4, 5)).shape == (4,)


def test_inference_policy_equals_learner_policy() -> None:
    nets = small_nets()
    nets.policy.obs_norm.update(torch.randn(100, 7) * 3 + 1)
    state = PolicyState.from_module(nets.policy, version=7)
    restored = PolicyState.from_arrays(state.to_arrays())
    assert restored.version == 7 and set(restored.arrays) == set(state.arrays)
    policy = InferencePolicy.from_state(restored)
    obs = np.random.default_rng(1).normal(size=(64, 7)).astype(np.float32)
    mean, logp_mean = policy.act(obs, deterministic=True)
    with torch.no_grad():
        ref = nets.policy(torch.from_numpy(obs))
    np.testing.assert_array_equal(mean, ref.numpy())
    actions, logp = policy.act(obs, rng=np.random.default_rng(3))
    again, _ = policy.act(obs, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(actions, again)
    ref_logp = gaussian_logp(torch.from_numpy(actions), ref, nets.policy.log_std)
    np.testing.assert_allclose(logp, ref_logp.numpy(), rtol=1e-5)
    assert actions.shape == (64, 28) and logp.shape == (64,) and actions.dtype == np.float32
    # Noise has the configured std exp(-1).
    assert np.std(actions - mean) == pytest.approx(np.exp(-1.0), rel=0.05)
    assert np.all(logp_mean > logp)


def test_bad_policy_state_and_obs_raise_data_error() -> None:
    arrays = PolicyState.from_module(small_nets().policy, 0).to_arrays()
    for key in ("version", "obs_norm.mean"):
        broken = dict(arrays)
        del broken[key]
        with pytest.raises(DataError, match=key):
            PolicyState.from_arrays(broken)
    arrays["net.2.weight"] = np.zeros((8, 3), np.float32)
    with pytest.raises(DataError):
        InferencePolicy.from_state(PolicyState.from_arrays(arrays))
    policy = InferencePolicy.from_state(PolicyState.from_module(small_nets().policy, 0))
    with pytest.raises(DataError, match="obs"):
        policy.act(np.zeros((3, 5), np.float32))

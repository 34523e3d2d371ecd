"""The actor's inference path: the policy MLP evaluated with numpy instead of torch.

At M = 16 envs the policy is three small matmuls; torch spends most of an `InferencePolicy.act` call on
per-op dispatch (normalize, 3 Linear + 2 ReLU, noise, log-prob: ~15 ops), about 11% of one actor core in
the profile of issue 13, against ~4% for the same arithmetic in numpy. `NumpyPolicy` copies the weights
out of an `InferencePolicy` once per policy version and evaluates the same function: normalize (clipped
to +-NORM_CLAMP), Linear/ReLU stack, Gaussian sample from the caller's `rng` (the same draws as
`InferencePolicy.act`, so a seeded actor samples the same noise), log-prob with the same formula. Results
equal torch's to float32 rounding (the learner recomputes old log-probs anyway). A network that is not a
plain Linear/ReLU stack keeps the torch path (`fast_policy` returns it unchanged).
"""

from __future__ import annotations

import math

import numpy as np
from torch import nn

from physhsi.errors import DataError
from physhsi.models import NORM_CLAMP, NORM_EPS, InferencePolicy

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _layers(net: nn.Sequential) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Returns [(W^T [In, Out], b [Out]) float32] of a Linear/ReLU/.../Linear stack, else None."""
    mods = list(net)
    linears = mods[0::2]
    acts = mods[1::2]
    if not mods or len(linears) != len(acts) + 1:
        return None
    if not all(isinstance(m, nn.Linear) and m.bias is not None for m in linears):
        return None
    if not all(type(m) is nn.ReLU for m in acts):
        return None
    out = []
    for lin in linears:
        assert isinstance(lin, nn.Linear)
        w = lin.weight.detach().cpu().numpy().astype(np.float32).T.copy()  # C-contiguous [In, Out]
        b = lin.bias.detach().cpu().numpy().astype(np.float32).copy()
        out.append((w, b))
    return out


class NumpyPolicy:
    """`InferencePolicy.act` in numpy for one policy version (actions [M, A], logp [M] from obs [M, Do])."""

    def __init__(self, policy: InferencePolicy, layers: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self.version = policy.version
        self.obs_dim = policy.obs_dim
        norm = policy.net.obs_norm
        # same casts as RunningNorm.normalize: float64 stats, std computed in float64, both used as float32
        self._mean = norm.mean.cpu().numpy().astype(np.float32)
        self._std = np.sqrt(norm.var.cpu().numpy() + NORM_EPS).astype(np.float32)
        self._layers = layers
        log_std = policy.net.log_std.detach().cpu().numpy().astype(np.float32)
        self._log_std = log_std  # [A]
        self._std_a = np.exp(log_std)  # [A] action std
        self._inv_std_a = np.exp(-log_std)  # [A]

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """Returns the action mean [M, A] float32 for raw observations `obs` [M, Do]."""
        x = (np.asarray(obs, np.float32) - self._mean) / self._std
        np.clip(x, -NORM_CLAMP, NORM_CLAMP, out=x)
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            x = x @ w
            x += b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def act(
        self, obs: np.ndarray, deterministic: bool = False, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Returns (actions [M, A] float32 normalized units, logp [M] float32) for obs [M, Do].

        Noise is drawn from `rng` exactly as `InferencePolicy.act` draws it; with `deterministic` the mean
        is returned and logp is that of the mean.
        """
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise DataError(f"policy obs: expected shape [M, {self.obs_dim}], got {list(obs.shape)}")
        mean = self.mean(obs)
        if deterministic:
            actions = mean
        else:
            gen = rng if rng is not None else np.random.default_rng()
            actions = mean + gen.standard_normal(mean.shape, dtype=np.float32) * self._std_a
        z = (actions - mean) * self._inv_std_a
        logp = (-0.5 * z * z - self._log_std - np.float32(_HALF_LOG_2PI)).sum(-1)
        return actions, logp.astype(np.float32, copy=False)


def fast_policy(policy: InferencePolicy) -> NumpyPolicy | InferencePolicy:
    """Returns a `NumpyPolicy` equal to `policy`, or `policy` itself when its MLP is not Linear/ReLU only."""
    layers = _layers(policy.net.net)
    return policy if layers is None else NumpyPolicy(policy, layers)

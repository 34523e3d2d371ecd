"""Policy, value and discriminator networks with their running normalizers (used by learner and actors).

The normalizer statistics are buffers inside `Networks`, so the weights an actor receives (`PolicyState`)
carry exactly the observation normalization the learner used: an actor's inference equals the learner's.

Initialization: hidden and output layers use PyTorch's default Linear init; the discriminator's logit layer
is drawn from U(-1, 1) with zero bias, the choice of the public AMP/ASE code (method.md section 4).
Actions are in normalized units. The Gaussian std exp(log_std) is per action dimension: a buffer the
learner schedules (`ppo.action_log_std` -> `ppo.action_log_std_final`) or, with `ppo.learn_action_std`,
a trained parameter. The policy's output layer starts at near-zero weights with its bias at
`init_action` (the standing pose for the humanoid), so the untrained policy's mean is a controller that
stands (issue 12: a default-initialised output made the initial policy fall in ~17 control steps).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypedDict, Unpack

import numpy as np
import torch
from torch import nn

from physhsi.errors import DataError

NORM_CLAMP = 5.0  # normalized inputs are clipped to +-5 std, as ProtoMotions / rl_games do
NORM_EPS = 1e-5
# Inputs to a normalizer update are clipped to +-NORM_INPUT_LIMIT first (and non-finite rows skipped), so
# its moments stay bounded (|mean| <= 1e6, var <= 1e12) whatever one batch holds. The service already
# bounds every fragment field far tighter (service.max_abs_*); this is the second line of defence.
NORM_INPUT_LIMIT = 1e6
DISC_LOGIT_INIT = 1.0


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int) -> nn.Sequential:
    """Returns a ReLU MLP in_dim -> hidden... -> out_dim (no activation on the output)."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, int(width)), nn.ReLU()]
        last = int(width)
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class RunningNorm(nn.Module):
    """Running mean/variance (float64 buffers) merged batch-wise; normalizes to zero mean, unit std."""

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, dim: int, input_limit: float = NORM_INPUT_LIMIT) -> None:
        super().__init__()
        self.input_limit = float(input_limit)  # not a buffer: checkpoints and PolicyState keep their layout
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> int:
        """Merges the statistics of `x` [N, dim] (or [N] for dim 1) into the running ones (Chan et al.).

        Rows holding NaN/Inf are skipped and values are clipped to +-`input_limit` before the merge, so one
        corrupt batch cannot move the mean to 1e38. Returns the number of rows merged.
        """
        x = x.reshape(-1, self.mean.shape[0]).to(torch.float64)
        finite = torch.isfinite(x).all(dim=1)
        if not bool(finite.all()):
            x = x[finite]
        x = torch.clamp(x, -self.input_limit, self.input_limit)
        n = float(x.shape[0])
        if n == 0:
            return 0
        b_mean = x.mean(0)
        b_var = x.var(0, unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta.square() * self.count * n / total
        self.mean.add_(delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)
        return int(n)

    def normalize(self, x: torch.Tensor, clip: bool = True) -> torch.Tensor:
        """Returns (x - mean) / std, clipped to +-NORM_CLAMP when `clip`, in x's dtype and shape."""
        mean = self.mean.to(x.dtype)
        std = torch.sqrt(self.var + NORM_EPS).to(x.dtype)
        out = (x - mean) / std
        return torch.clamp(out, -NORM_CLAMP, NORM_CLAMP) if clip else out

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        """Returns x * std + mean (inverse of `normalize` without the clip), in x's dtype."""
        return x * torch.sqrt(self.var + NORM_EPS).to(x.dtype) + self.mean.to(x.dtype)


OUTPUT_INIT_SCALE = 0.01  # policy output weights start this small: the initial mean is ~ init_action


class PolicyOptions(TypedDict, total=False):
    """The optional settings of a `PolicyNet` (which `Networks` passes on): `learn_std` (default False)
    trains the log-std as a parameter; `init_action` [A] (normalized action units, default None) is the
    initial mean, set by shrinking the output weights and setting the output bias."""

    learn_std: bool
    init_action: np.ndarray | None


class PolicyNet(nn.Module):
    """Observation normalizer + MLP -> Gaussian mean; log-std [A] is a buffer or (learn_std) a parameter."""

    log_std: torch.Tensor

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: Sequence[int],
        log_std: float,
        **options: Unpack[PolicyOptions],
    ) -> None:
        super().__init__()
        self.obs_norm = RunningNorm(obs_dim)
        self.net = mlp(obs_dim, hidden, action_dim)
        init = torch.full((action_dim,), float(log_std))
        if options.get("learn_std", False):
            self.log_std = nn.Parameter(init)
        else:
            self.register_buffer("log_std", init)
        init_action = options.get("init_action")
        if init_action is not None:
            out = self.net[-1]
            assert isinstance(out, nn.Linear)
            with torch.no_grad():
                out.weight.mul_(OUTPUT_INIT_SCALE)
                out.bias.copy_(torch.as_tensor(np.asarray(init_action, np.float32).reshape(action_dim)))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns the action mean [N, A] (normalized action units) for raw observations `obs` [N, Do]."""
        return self.net(self.obs_norm.normalize(obs))


def gaussian_logp(actions: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Returns log N(actions | mean, exp(log_std)^2) summed over the last axis: [N]."""
    z = (actions - mean) * torch.exp(-log_std)
    return (-0.5 * z.square() - log_std - 0.5 * math.log(2.0 * math.pi)).sum(-1)


class Networks(nn.Module):
    """Policy, value and discriminator MLPs plus the normalizers for obs, value targets and disc inputs.

    The value MLP predicts *normalized* values; `value()` returns them in reward units. The policy and
    value networks share the observation normalizer (the policy's), as in the public AMP code.
    """

    def __init__(
        self,
        obs_dim: int,
        amp_dim: int,
        action_dim: int,
        *,
        policy_hidden: Sequence[int],
        value_hidden: Sequence[int],
        disc_hidden: Sequence[int],
        action_log_std: float,
        **policy_options: Unpack[PolicyOptions],
    ) -> None:
        super().__init__()
        self.policy = PolicyNet(obs_dim, action_dim, policy_hidden, action_log_std, **policy_options)
        self.value_net = mlp(obs_dim, value_hidden, 1)
        self.value_norm = RunningNorm(1)
        self.amp_norm = RunningNorm(amp_dim)
        self.disc = mlp(amp_dim, disc_hidden, 1)
        logit = self.disc_logit_layer()
        nn.init.uniform_(logit.weight, -DISC_LOGIT_INIT, DISC_LOGIT_INIT)
        nn.init.zeros_(logit.bias)

    def disc_logit_layer(self) -> nn.Linear:
        """Returns the discriminator's last Linear layer (the one the logit regularizer penalizes)."""
        layer = self.disc[-1]
        assert isinstance(layer, nn.Linear)
        return layer

    def value_normalized(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns the value head output [N] in normalized value units for raw obs [N, Do]."""
        return self.value_net(self.policy.obs_norm.normalize(obs)).squeeze(-1)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns V(obs) [N] in reward units (denormalized) for raw obs [N, Do]."""
        return self.value_norm.denormalize(self.value_normalized(obs))

    def disc_logits_normalized(self, amp_normed: torch.Tensor) -> torch.Tensor:
        """Returns discriminator logits [N] for already-normalized AMP observations [N, Da]."""
        return self.disc(amp_normed).squeeze(-1)

    def disc_logits(self, amp_obs: torch.Tensor) -> torch.Tensor:
        """Returns discriminator logits [N] for raw AMP observations [N, Da] (incl. object features)."""
        return self.disc_logits_normalized(self.amp_norm.normalize(amp_obs))


@dataclass(frozen=True)
class PolicyState:
    """A versioned snapshot of the policy weights and obs-normalizer stats, as named arrays only.

    `arrays` keys are `PolicyNet.state_dict()` keys (e.g. 'net.0.weight', 'obs_norm.mean', 'log_std').
    """

    version: int
    arrays: dict[str, np.ndarray]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Returns a flat name -> array dict including 'version' (int64 scalar), ready for a raw codec."""
        out = {k: np.ascontiguousarray(v) for k, v in self.arrays.items()}
        out["version"] = np.asarray(self.version, dtype=np.int64)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> PolicyState:
        """Returns the PolicyState encoded by `to_arrays`; raises DataError naming a missing/bad field."""
        if "version" not in arrays:
            raise DataError("policy state: missing field 'version'")
        version = np.asarray(arrays["version"])
        if version.shape != () or not np.issubdtype(version.dtype, np.integer):
            raise DataError(f"policy state field 'version': expected an integer scalar, got {version!r}")
        rest = {k: np.asarray(v) for k, v in arrays.items() if k != "version"}
        for key in ("log_std", "obs_norm.mean", "obs_norm.var", "net.0.weight"):
            if key not in rest:
                raise DataError(f"policy state: missing field '{key}'")
        return cls(version=int(version), arrays=rest)

    @classmethod
    def from_module(cls, policy: PolicyNet, version: int) -> PolicyState:
        """Returns a snapshot (CPU numpy copies) of `policy` tagged with `version`."""
        arrays = {k: v.detach().cpu().numpy().copy() for k, v in policy.state_dict().items()}
        return cls(version=version, arrays=arrays)


def _hidden_from_arrays(arrays: dict[str, np.ndarray]) -> tuple[int, int, list[int]]:
    """Returns (obs_dim, action_dim, hidden widths) recovered from the Linear weight shapes in `arrays`."""
    idx = sorted(int(k.split(".")[1]) for k in arrays if k.startswith("net.") and k.endswith(".weight"))
    shapes = [arrays[f"net.{i}.weight"].shape for i in idx]
    if any(len(s) != 2 for s in shapes):
        raise DataError("policy state: weight arrays must be 2-D")
    return int(shapes[0][1]), int(shapes[-1][0]), [int(s[0]) for s in shapes[:-1]]


class InferencePolicy:
    """CPU inference for actors: the learner's PolicyNet rebuilt from a PolicyState (no grad)."""

    def __init__(self, net: PolicyNet, version: int) -> None:
        self.net = net.eval()
        self.version = version

    @classmethod
    def from_state(cls, state: PolicyState) -> InferencePolicy:
        """Returns a policy rebuilt from `state`; raises DataError if the arrays don't fit together."""
        obs_dim, action_dim, hidden = _hidden_from_arrays(state.arrays)
        net = PolicyNet(obs_dim, action_dim, hidden, 0.0)
        tensors = {k: torch.from_numpy(np.array(v)) for k, v in state.arrays.items()}
        try:
            net.load_state_dict(tensors, strict=True)
        except RuntimeError as exc:
            raise DataError(f"policy state (version {state.version}): {exc}") from None
        return cls(net, state.version)

    @property
    def obs_dim(self) -> int:
        """Returns the observation dimension Do the policy expects."""
        return int(self.net.obs_norm.mean.shape[0])

    @torch.no_grad()
    def act(
        self, obs: np.ndarray, deterministic: bool = False, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Returns (actions [M, A] float32 normalized units, logp [M] float32) for obs [M, Do].

        Noise is drawn from `rng` (numpy) so rollouts are reproducible from the actor's seed. With
        `deterministic` the mean is returned and logp is that of the mean.
        """
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise DataError(f"policy obs: expected shape [M, {self.obs_dim}], got {list(obs.shape)}")
        mean = self.net(torch.from_numpy(np.asarray(obs, dtype=np.float32)))
        if deterministic:
            actions = mean
        else:
            gen = rng if rng is not None else np.random.default_rng()
            noise = torch.from_numpy(gen.standard_normal(mean.shape, dtype=np.float32))
            actions = mean + noise * torch.exp(self.net.log_std)
        logp = gaussian_logp(actions, mean, self.net.log_std)
        return actions.numpy(), logp.numpy()

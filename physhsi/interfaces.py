"""The interfaces between the parts, in one place (as acme's `core.py` names Actor, Learner and
VariableSource): what a rollout loop needs from a vector env and a policy, what the learner service needs
from a training core, and how weights travel (a sink the learner publishes to, a source an actor polls).

Structural (`typing.Protocol`): `physhsi.envs.VecEnv`, `physhsi.models.InferencePolicy` /
`actors.fast_policy.NumpyPolicy`, `learner.learner.Learner` / the sink learner, and the weight hubs and
sources in `transport/` satisfy them without inheriting. Nothing here imports the service or Ray.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from physhsi.fragment import Fragment


# -- rollout: environments and policies -----------------------------------------------------------------
class StepLike(Protocol):
    """What `VecEnv.step` returns (see physhsi.envs.vec_env.VecStep)."""

    @property
    def obs(self) -> np.ndarray: ...

    @property
    def amp_obs(self) -> np.ndarray: ...

    @property
    def reward(self) -> np.ndarray: ...

    @property
    def terminated(self) -> np.ndarray: ...

    @property
    def truncated(self) -> np.ndarray: ...

    @property
    def final_obs(self) -> np.ndarray: ...

    @property
    def episode_return(self) -> np.ndarray: ...

    @property
    def episode_success(self) -> np.ndarray: ...


class EnvsLike(Protocol):
    """A vector environment of M envs with auto-reset."""

    num_envs: int

    def reset(self) -> np.ndarray: ...

    def step(self, actions: np.ndarray) -> StepLike: ...


class PolicyLike(Protocol):
    """A CPU policy: actions [M, 28] and log-probs [M] for observations [M, Do]."""

    version: int

    def act(
        self, obs: np.ndarray, deterministic: bool = False, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]: ...


# -- learner: the training core the service drives ------------------------------------------------------
class PolicyStateLike(Protocol):
    """A versioned policy snapshot (`physhsi.models.PolicyState` satisfies it)."""

    @property
    def version(self) -> int: ...

    def to_arrays(self) -> dict[str, np.ndarray]: ...


class Core(Protocol):
    """What the service needs from a learner core (`learner.learner.Learner` satisfies it)."""

    def ingest(self, fragment: Fragment) -> bool: ...

    def ready(self) -> bool: ...

    def update(self) -> dict[str, float]: ...

    def policy_state(self) -> PolicyStateLike: ...


# -- weights: learner -> actors -------------------------------------------------------------------------
@dataclass(frozen=True)
class WeightsSnapshot:
    """One published policy: `version` and name -> array (as `PolicyState.to_arrays()`)."""

    version: int
    arrays: dict[str, np.ndarray]


class WeightSink(Protocol):
    """Where the learner publishes weights."""

    def publish(self, version: int, arrays: dict[str, np.ndarray]) -> None: ...

    def close(self) -> None: ...


class WeightSource(Protocol):
    """Where an actor gets weights from."""

    def poll(self, have_version: int, timeout: float = 0.0) -> WeightsSnapshot | None: ...

    def close(self) -> None: ...

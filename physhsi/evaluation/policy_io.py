"""Reading the policy out of a learner checkpoint without building a Learner (no optimizer, no demos).

A learner checkpoint (`learner.checkpoint`) stores `Learner.state_dict()`, whose `nets` entry is the
`Networks.state_dict()`: the policy's tensors are the keys under `policy.` (`policy.net.0.weight`,
`policy.obs_norm.mean`, `policy.log_std`, ...). Stripping that prefix gives exactly the arrays of a
`PolicyState`, which `InferencePolicy.from_state` rebuilds. The file is read with
`torch.load(weights_only=True)` (via `physhsi.run.checkpoint_file.read_checkpoint`), so nothing is unpickled.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from physhsi.config import Config
from physhsi.errors import DataError
from physhsi.models import InferencePolicy, PolicyState
from physhsi.run.checkpoint_file import POLICY_PREFIX, checkpoint_config, policy_tensors, read_checkpoint


@dataclass(frozen=True)
class LoadedPolicy:
    """A checkpoint's policy snapshot and the resolved config it was trained with."""

    state: PolicyState
    cfg: Config
    source: str


def policy_state_from_payload(payload: dict[str, Any], source: str | Path = "checkpoint") -> PolicyState:
    """Returns the PolicyState (CPU numpy arrays, version = learner version) in a checkpoint payload.

    Raises DataError naming `source` and the field when the payload has no usable policy tensors.
    """
    arrays = {
        key[len(POLICY_PREFIX) :]: value.detach().cpu().numpy().copy()
        for key, value in policy_tensors(payload, source).items()
    }
    version = payload["learner"].get("version", 0)
    try:
        state = PolicyState.from_arrays({**arrays, "version": np.asarray(int(version), dtype=np.int64)})
        InferencePolicy.from_state(state)  # fail here, naming the file, if the shapes don't fit together
    except (DataError, TypeError, ValueError) as exc:
        raise DataError(f"{source}: checkpoint field 'learner.nets': {exc}") from None
    return state


def load_policy(path: str | Path) -> LoadedPolicy:
    """Returns the policy snapshot and training config of the learner checkpoint at `path`.

    Raises DataError (missing, torn or foreign file; missing fields) or ConfigError (bad stored config).
    """
    payload = read_checkpoint(path)
    return LoadedPolicy(policy_state_from_payload(payload, path), checkpoint_config(payload, path), str(path))

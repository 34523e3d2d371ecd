"""The transport-only sink core serves weights that real actors can load."""

import numpy as np

from learner.service.core_factory import sink_core
from physhsi.config import load_config
from physhsi.models import InferencePolicy, PolicyState


def test_sink_core_weights_load_into_an_actor_policy() -> None:
    cfg = load_config("configs/smoke.yaml")
    core = sink_core(cfg, obs_dim=150)
    state = core.policy_state()
    policy = InferencePolicy.from_state(PolicyState.from_arrays(state.to_arrays()))
    actions, logp = policy.act(np.zeros((3, 150), np.float32), deterministic=True)
    assert actions.shape == (3, 28) and np.isfinite(logp).all()

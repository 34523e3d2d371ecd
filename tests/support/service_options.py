"""ServiceOptions for tests, built from the config dataclasses like the real service's.

Defaults differ from a run's only where a test service must not collide: any free gRPC/HTTP port, no run
dir (no version mark, no previews) and no checkpoints. `sets` overrides config keys by dotted path, e.g.
`{"ppo.max_policy_lag": 4, "service.status_port": -1}` (-1 = no HTTP server).
"""

from __future__ import annotations

from collections.abc import Mapping

from learner.service.server import ServiceOptions
from physhsi.config import Config
from physhsi.config.loader import with_values

TEST_DEFAULTS: dict[str, object] = {
    "service.grpc_port": 0,
    "service.status_port": 0,
    "learner.run_dir": "",
    "learner.checkpoint_every_updates": 0,
}


def config_for_tests(sets: Mapping[str, object] | None = None, cfg: Config | None = None) -> Config:
    """Returns `cfg` (default: the defaults) with TEST_DEFAULTS, then `sets`, applied (not validated)."""
    return with_values(cfg if cfg is not None else Config(), {**TEST_DEFAULTS, **dict(sets or {})})


def service_options(
    obs_dim: int, amp_dim: int, sets: Mapping[str, object] | None = None, cfg: Config | None = None
) -> ServiceOptions:
    """Returns the options of `config_for_tests(sets, cfg)` for fragments of these dims."""
    return ServiceOptions.from_config(config_for_tests(sets, cfg), obs_dim, amp_dim)

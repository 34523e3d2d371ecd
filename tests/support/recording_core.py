"""A sink core that also keeps what it ingests, so service tests can inspect the fragments that got through.

The production sink (`learner.service.sink_learner.SinkCore`) only counts; keeping fragments is a test's
need, so it lives here.
"""

from __future__ import annotations

import numpy as np

from learner.service.sink_learner import SinkCore
from learner.service.synthetic import mlp_arrays
from physhsi.fragment import Fragment
from physhsi.humanoid.constants import NUM_DOFS


class RecordingCore(SinkCore):
    """SinkCore that keeps the first `keep` fragments it ingests, in order, in `fragments`."""

    def __init__(self, obs_dim: int, batch_samples: int = 10**9, keep: int = 100) -> None:
        super().__init__(mlp_arrays(np.random.default_rng(0), obs_dim, (8,), NUM_DOFS), batch_samples)
        self.keep = keep
        self.fragments: list[Fragment] = []

    def ingest(self, fragment: Fragment) -> bool:
        """Returns SinkCore.ingest's answer after keeping the fragment (while fewer than `keep` are kept)."""
        accepted = super().ingest(fragment)
        if len(self.fragments) < self.keep:  # the service's one training thread ingests: no lock needed
            self.fragments.append(fragment)
        return accepted

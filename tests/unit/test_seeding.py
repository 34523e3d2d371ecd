"""Deterministic seeding helper."""

import numpy as np
import torch

from physhsi.seeding import derive_seed, seed_everything


def test_seed_everything_is_reproducible() -> None:
    a = seed_everything(7).normal(size=4), torch.rand(3)
    b = seed_everything(7).normal(size=4), torch.rand(3)
    assert np.array_equal(a[0], b[0]) and torch.equal(a[1], b[1])
    c = seed_everything(8).normal(size=4)
    assert not np.array_equal(a[0], c)


def test_derive_seed_is_stable_and_distinct() -> None:
    assert derive_seed(1, "actor-0", 3) == derive_seed(1, "actor-0", 3)
    seeds = {derive_seed(1, "actor-0", i) for i in range(100)}
    assert len(seeds) == 100
    assert derive_seed(1, "actor-0") != derive_seed(1, "actor-1")

"""Deterministic seeding used by the CLI, the learner and every test."""

from __future__ import annotations

import os
import random
import zlib

import numpy as np


def seed_everything(seed: int) -> np.random.Generator:
    """Seeds Python, NumPy and torch (CPU and CUDA) and returns a fresh NumPy Generator for `seed`."""
    random.seed(seed)
    np.random.seed(seed % (2**32))
    os.environ.setdefault("PYTHONHASHSEED", str(seed))
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass
    return np.random.default_rng(seed)


def derive_seed(base: int, *keys: int | str) -> int:
    """Returns a stable 63-bit seed derived from `base` and `keys` (e.g. actor id, env index)."""
    seq = np.random.SeedSequence([base & 0xFFFFFFFF, *[_key(k) for k in keys]])
    lo, hi = (int(v) for v in seq.generate_state(2, dtype=np.uint32))
    return (lo | (hi << 32)) & (2**63 - 1)


def _key(k: int | str) -> int:
    if isinstance(k, int):
        return k & 0xFFFFFFFF
    return zlib.crc32(k.encode())

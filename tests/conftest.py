"""Shared pytest fixtures: seeding, paths to shared test data, GPU skipping."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from physhsi.seeding import seed_everything

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO_ROOT / ".." / "shared" / "data").resolve()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skips `gpu`-marked tests when CUDA is unavailable."""
    try:
        import torch

        has_cuda = torch.cuda.is_available()
    except ImportError:  # pragma: no cover
        has_cuda = False
    if has_cuda:
        return
    skip = pytest.mark.skip(reason="needs CUDA")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session", autouse=True)
def compiled_env_kernels() -> None:
    """Compiles the numba env kernels once per session (or loads them from the cache), before any test
    times a step or starts actor processes that would each compile them."""
    from physhsi.envs.warmup import warm_up

    warm_up()


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """Runs the test with one torch thread: tiny networks gain nothing from intra-op threads, and spinning
    threads stall on a shared 2-core VM."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator (seed 0); also seeds python, numpy and torch globals."""
    return seed_everything(0)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ../shared/data (third-party clips and meshes); skips when absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return REPO_ROOT

"""ActorPool on a real (private) Ray cluster: scaling down never waits on actors that never started."""

from __future__ import annotations

import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from typing import Any

import pytest

from actors.pool import ActorPool
from tests.support.train_support import wait_for

pytestmark = [pytest.mark.ray]


@pytest.fixture
def private_ray() -> Iterator[Any]:
    """A Ray cluster of our own: 1 CPU, its own temp dir and namespace, so no other cluster is joined."""
    import ray

    assert not ray.is_initialized()
    tag = uuid.uuid4().hex[:8]
    with tempfile.TemporaryDirectory(prefix=f"rp{tag}", dir="/tmp") as temp:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, namespace=f"pool-{tag}",
                 object_store_memory=80 * 1024 * 1024, _temp_dir=temp)  # fmt: skip
        try:
            yield ray
        finally:
            ray.shutdown()


def test_scale_down_kills_pending_actors_without_waiting(private_ray: Any) -> None:
    class Idle:  # defined here so Ray ships it by value
        def __init__(self, name: str) -> None:
            self.name, self._stop = name, threading.Event()

        def run(self) -> str:
            self._stop.wait()
            return self.name

        def stop(self) -> bool:
            self._stop.set()
            return True

    pool = ActorPool(private_ray.remote(num_cpus=1)(Idle), (), stop_timeout_s=10.0)
    pool.scale_to(6)  # 1 CPU: one actor starts, five stay pending forever
    # Ray picks which of the six gets the CPU (not always the first submitted): wait for any one.
    ready, _ = private_ray.wait([s.ready_ref for s in pool.slots], num_returns=1, timeout=60)
    assert ready, "no actor started within 60 s"
    first = next(s for s in pool.slots if s.ready_ref == ready[0])
    t0 = time.monotonic()
    pool.scale_to(1)
    assert time.monotonic() - t0 < 3.0  # was 10 s per pending actor
    assert [s.name for s in pool.slots] == [first.name]  # the pending ones went, the running one stayed
    pool.scale_to(2)  # the freed-up cancellations do not block a new pending actor either
    t0 = time.monotonic()
    pool.stop_all()
    assert time.monotonic() - t0 < 5.0 and len(pool) == 0
    assert private_ray.get(first.run_ref, timeout=10) == first.name  # it was stopped, not just killed
    wait_for(lambda: not private_ray.available_resources().get("CPU", 0) < 1, 30, "the CPU to be free")

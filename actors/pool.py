"""A pool of Ray rollout actors that the driver scales up and down while training runs.

Ray restarts a crashed actor process (bounded by `max_restarts`) and re-runs its pending `run` call
(`max_task_retries=-1`), so an actor that was SIGKILLed comes back with a new incarnation id by itself.
The pool only tracks which actors exist, starts/stops them to match the desired count, and reports actors
whose restarts are exhausted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)


@dataclass
class _Slot:
    name: str
    handle: Any
    run_ref: Any


@dataclass
class ActorPool:
    """Keeps `len(self)` Ray rollout actors running `run()`; `actor_cls` is the `ray.remote` class."""

    actor_cls: Any
    actor_args: tuple[Any, ...]
    max_restarts: int = 3
    name_prefix: str = "actor"
    slots: list[_Slot] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    _next_index: int = 0

    def __len__(self) -> int:
        return len(self.slots)

    def scale_to(self, count: int) -> None:
        """Starts or stops actors until `count` are running (newest stopped first)."""
        while len(self.slots) < count:
            self._start_one()
        while len(self.slots) > count:
            slot = self.slots.pop()
            self._stop(slot)

    def _start_one(self) -> None:
        name = f"{self.name_prefix}-{self._next_index}"
        self._next_index += 1
        handle = self.actor_cls.options(
            max_restarts=self.max_restarts, max_task_retries=-1, max_concurrency=2
        ).remote(name, *self.actor_args)
        self.slots.append(_Slot(name, handle, handle.run.remote()))
        log.info("started rollout actor %s", name)

    def poll(self) -> list[str]:
        """Returns names of actors whose `run` ended (cleanly or after exhausting restarts) and drops them."""
        import ray

        if not self.slots:
            return []
        refs = [s.run_ref for s in self.slots]
        done, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        ended = []
        for slot in [s for s in self.slots if s.run_ref in done]:
            try:
                ray.get(slot.run_ref)
                log.info("rollout actor %s finished", slot.name)
            except Exception as exc:  # RayActorError once restarts are exhausted, or a bug in the loop
                log.error("rollout actor %s failed for good: %s", slot.name, exc)
                self.failed.append(slot.name)
            self.slots.remove(slot)
            ended.append(slot.name)
        return ended

    def _stop(self, slot: _Slot, timeout_s: float = 10.0) -> None:
        import ray

        try:
            ray.get(slot.handle.stop.remote(), timeout=timeout_s)
            ray.get(slot.run_ref, timeout=timeout_s)
        except Exception as exc:  # the actor may already be gone; kill to be sure
            log.warning("rollout actor %s did not stop cleanly (%s); killing it", slot.name, exc)
        ray.kill(slot.handle, no_restart=True)

    def stop_all(self) -> None:
        """Asks every actor to flush its last fragment and stop, then kills the processes."""
        while self.slots:
            self._stop(self.slots.pop())

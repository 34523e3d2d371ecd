"""A pool of Ray rollout actors that the driver scales up and down while training runs.

Ray restarts a crashed actor process (bounded by `max_restarts`) and re-runs its pending `run` call
(`max_task_retries=-1`), so an actor that was SIGKILLed comes back with a new incarnation id by itself.
The pool only tracks which actors exist, starts/stops them to match the desired count, and reports actors
whose restarts are exhausted.

Scaling down never waits on an actor that has not started: asked for more actors than the cluster has
CPUs, Ray leaves the rest pending, and a pending actor cannot run `stop`. Those are killed at once (which
cancels their creation); started ones are asked to stop all together and share one deadline, so a scale
down or shutdown takes at most `stop_timeout_s`, not that per actor.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)


@dataclass(eq=False)  # slots compare by identity (handles and refs are not values)
class _Slot:
    name: str
    handle: Any
    run_ref: Any
    ready_ref: Any = None  # `__ray_ready__` call: resolves once the actor process is up


def _resolved(refs: list[Any]) -> set[Any]:
    """Returns the subset of `refs` that are done now (never blocks)."""
    import ray

    if not refs:
        return set()
    done, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
    return set(done)


@dataclass
class ActorPool:
    """Keeps `len(self)` Ray rollout actors running `run()`; `actor_cls` is the `ray.remote` class."""

    actor_cls: Any
    actor_args: tuple[Any, ...]
    max_restarts: int = 3
    name_prefix: str = "actor"
    stop_timeout_s: float = 10.0  # the longest a scale-down or stop_all waits for started actors to flush
    slots: list[_Slot] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    _next_index: int = 0

    def __len__(self) -> int:
        return len(self.slots)

    def scale_to(self, count: int) -> None:
        """Starts or stops actors until `count` exist; not-yet-started ones go first, then the newest."""
        while len(self.slots) < count:
            self._start_one()
        excess = len(self.slots) - max(count, 0)
        if excess <= 0:
            return
        started = _resolved([s.ready_ref for s in self.slots if s.ready_ref is not None])
        order = sorted(
            reversed(self.slots), key=lambda s: s.ready_ref in started
        )  # stable: pending first, newest first within each group
        doomed = order[:excess]
        self.slots = [s for s in self.slots if s not in doomed]
        self._stop_many(doomed, started)

    def _start_one(self) -> None:
        name = f"{self.name_prefix}-{self._next_index}"
        self._next_index += 1
        handle = self.actor_cls.options(
            max_restarts=self.max_restarts, max_task_retries=-1, max_concurrency=2
        ).remote(name, *self.actor_args)
        self.slots.append(_Slot(name, handle, handle.run.remote(), handle.__ray_ready__.remote()))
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

    def _stop_many(self, slots: list[_Slot], started: set[Any] | None = None) -> None:
        """Kills pending actors at once; asks started ones to flush and stop, waits once, then kills them."""
        import ray

        if started is None:
            started = _resolved([s.ready_ref for s in slots if s.ready_ref is not None])
        running = [s for s in slots if s.ready_ref in started]
        for slot in slots:
            if slot not in running:
                log.info("rollout actor %s never started; cancelling it", slot.name)
                ray.kill(slot.handle, no_restart=True)
        for slot in running:
            slot.handle.stop.remote()
        refs = [s.run_ref for s in running]
        done = set(ray.wait(refs, num_returns=len(refs), timeout=self.stop_timeout_s)[0]) if refs else set()
        for slot in running:
            if slot.run_ref not in done:
                log.warning("rollout actor %s did not stop within %.0f s; killing it", slot.name,
                            self.stop_timeout_s)  # fmt: skip
            ray.kill(slot.handle, no_restart=True)

    def stop_all(self) -> None:
        """Asks every actor to flush its last fragment and stop, then kills the processes."""
        slots, self.slots = self.slots, []
        self._stop_many(slots)

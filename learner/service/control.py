"""Control state of a run: desired actor count, collection pause and the actor registry with heartbeats.

The learner process holds the authoritative copy in memory. With a Redis URL it is mirrored into Redis
(JSON values, no pickle) so it survives a learner restart; Redis outages only mark the mirror dirty and the
next `sync()` rewrites everything, which also repairs a Redis that restarted empty.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import redis

from physhsi.errors import ConfigError, PhyshsiError
from transport.ids import id_problem
from transport.weights_redis import REDIS_ERRORS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ActorRecord:
    """One registered actor. Times are Unix seconds; `restarts` counts new incarnations of the same id.

    `next_seq` is the fragment seq the actor said (at its latest Register) it sends from: the anchor of the
    seq window of an incarnation whose first fragment the learner has not seen yet (`ingest.SeqWindow`).
    """

    actor_id: str
    host: str
    num_envs: int
    incarnation: str
    registered_at: float
    last_seen: float
    restarts: int = 0
    policy_version: int = -1
    next_seq: int = 0


class TooManyActors(PhyshsiError):
    """Register of a new actor id while `max_registered` ids are registered (gRPC RESOURCE_EXHAUSTED)."""


class RedisControlMirror:
    """Writes the control state to `{prefix}:control` and `{prefix}:actors` hashes; reads it back at start."""

    def __init__(self, client: redis.Redis, prefix: str) -> None:
        self.client = client
        self.control_key = f"{prefix}:control"
        self.actors_key = f"{prefix}:actors"

    def load(self) -> tuple[dict[str, str], dict[str, ActorRecord]]:
        """Returns (control fields, actor records) stored in Redis; raises redis errors when unreachable."""
        control = {_s(k): _s(v) for k, v in self.client.hgetall(self.control_key).items()}  # type: ignore[union-attr]
        actors = {}
        for key, raw in self.client.hgetall(self.actors_key).items():  # type: ignore[union-attr]
            try:
                actors[_s(key)] = ActorRecord(**json.loads(raw))
            except (TypeError, ValueError) as exc:  # a foreign or corrupt entry must not stop the learner
                log.warning("ignoring bad actor record %r in redis: %s", key, exc)
        return control, actors

    def write_actor(self, record: ActorRecord) -> None:
        """Stores one actor record (JSON)."""
        self.client.hset(self.actors_key, record.actor_id, json.dumps(asdict(record)))

    def delete_actors(self, actor_ids: list[str]) -> None:
        """Removes the records of `actor_ids` (expired registrations)."""
        if actor_ids:
            self.client.hdel(self.actors_key, *actor_ids)

    def write_all(self, control: dict[str, str], actors: list[ActorRecord]) -> None:
        """Replaces both hashes atomically (MULTI/EXEC)."""
        pipe = self.client.pipeline(transaction=True)
        pipe.delete(self.control_key, self.actors_key)
        pipe.hset(self.control_key, mapping=control)  # type: ignore[arg-type]
        if actors:
            pipe.hset(self.actors_key, mapping={a.actor_id: json.dumps(asdict(a)) for a in actors})
        pipe.execute()

    def intact(self) -> bool:
        """Returns True when the control hash still exists (False after Redis restarted without data)."""
        return bool(self.client.exists(self.control_key))


def _s(value: Any) -> str:
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value)


def _valid_record(key: str, rec: ActorRecord) -> bool:
    """Returns True when a record read from Redis follows the id rules of Register (`ids.id_problem`).

    Redis is not the learner's own memory: a foreign writer, an older learner or a hand edit may have put
    a megabyte id or terminal escapes there. A bad record is dropped with a warning that shows at most 64
    characters of the key, escaped.
    """
    fields = {"actor_id": rec.actor_id, "incarnation": rec.incarnation}
    problems = [f"{name} {why}" for name, value in fields.items() if (why := id_problem(str(value)))]
    if (why := id_problem(str(rec.host), allow_empty=True)) is not None:
        problems.append(f"host {why}")
    if rec.actor_id != key:
        problems.append("actor_id differs from its hash field")
    if problems:
        log.warning("ignoring actor record %s in redis: %s", ascii(key[:64]), "; ".join(problems))
    return not problems


class ControlState:
    """Thread-safe registry + control flags, optionally mirrored to Redis."""

    def __init__(
        self,
        desired_actors: int,
        mirror: RedisControlMirror | None = None,
        clock: Callable[[], float] = time.time,
        max_actors: int = 1 << 16,
        max_registered: int = 1024,
    ) -> None:
        self._lock = threading.Lock()
        self.max_actors = int(max_actors)  # bounds desired_actors (actors.max_actors)
        self.max_registered = max(1, int(max_registered))  # bounds registered ids (memory)
        self._clock = clock
        self._mirror = mirror
        self._dirty = mirror is not None
        self.desired_actors = int(desired_actors)
        self.paused = False
        self._actors: dict[str, ActorRecord] = {}
        if mirror is not None:
            self._load(mirror)

    def _load(self, mirror: RedisControlMirror) -> None:
        try:
            control, actors = mirror.load()
        except REDIS_ERRORS as exc:
            log.warning("redis unreachable at start; control state starts empty: %s", exc)
            return
        if "desired_actors" in control:
            self.desired_actors = min(int(control["desired_actors"]), self.max_actors)
            self.paused = control.get("paused", "0") == "1"
        self._actors = {key: rec for key, rec in actors.items() if _valid_record(key, rec)}
        if len(self._actors) < len(actors):
            self._dirty = True  # the next sync rewrites Redis without the dropped records

    def register(
        self, actor_id: str, host: str, num_envs: int, incarnation: str, next_seq: int = 0
    ) -> ActorRecord:
        """Returns the new record of `actor_id`; a changed incarnation counts one restart.

        Raises TooManyActors when `actor_id` is new and `max_registered` ids are registered already.
        """
        now = self._clock()
        with self._lock:
            old = self._actors.get(actor_id)
            if old is None and len(self._actors) >= self.max_registered:
                raise TooManyActors(
                    f"{len(self._actors)} actors are registered, the limit of "
                    f"service.max_registered_actors={self.max_registered}"
                )
            restarts = 0 if old is None else old.restarts + int(old.incarnation != incarnation)
            rec = ActorRecord(
                actor_id, host, int(num_envs), incarnation, now, now, restarts, next_seq=int(next_seq)
            )
            self._actors[actor_id] = rec
        self._write(lambda m: m.write_actor(rec))
        return rec

    def heartbeat(self, actor_id: str, incarnation: str, policy_version: int) -> bool:
        """Returns False when `actor_id`/`incarnation` is not registered; else refreshes last_seen."""
        with self._lock:
            old = self._actors.get(actor_id)
            if old is None or old.incarnation != incarnation:
                return False
            rec = replace(old, last_seen=self._clock(), policy_version=int(policy_version))
            self._actors[actor_id] = rec
        self._write(lambda m: m.write_actor(rec))
        return True

    def touch(self, actor_id: str) -> None:
        """Marks `actor_id` as seen now (a fragment arrived) without a Redis write."""
        with self._lock:
            old = self._actors.get(actor_id)
            if old is not None:
                self._actors[actor_id] = replace(old, last_seen=self._clock())

    def expire(self, max_age: float) -> list[str]:
        """Removes the records not seen for more than `max_age` seconds; returns their actor ids, sorted."""
        cutoff = self._clock() - max_age
        with self._lock:
            gone = sorted(key for key, rec in self._actors.items() if rec.last_seen < cutoff)
            for key in gone:
                del self._actors[key]
        if gone:
            log.info("registrations expired (no heartbeat for %.0f s): %s", max_age, ", ".join(gone))
            self._write(lambda m: m.delete_actors(gone))
        return gone

    def get(self, actor_id: str) -> ActorRecord | None:
        """Returns the record of `actor_id`, or None."""
        with self._lock:
            return self._actors.get(actor_id)

    def actors(self) -> list[ActorRecord]:
        """Returns all records sorted by actor id."""
        with self._lock:
            return sorted(self._actors.values(), key=lambda r: r.actor_id)

    def set_control(self, desired_actors: int | None = None, paused: bool | None = None) -> tuple[int, bool]:
        """Updates the given flags and returns (desired_actors, paused).

        Raises ConfigError when `desired_actors` is outside [0, max_actors] (nothing is changed then).
        """
        if desired_actors is not None and not 0 <= int(desired_actors) <= self.max_actors:
            raise ConfigError(
                f"desired_actors {desired_actors}: must be in [0, actors.max_actors={self.max_actors}]"
            )
        with self._lock:
            if desired_actors is not None:
                self.desired_actors = int(desired_actors)
            if paused is not None:
                self.paused = bool(paused)
            result = (self.desired_actors, self.paused)
        self._dirty = self._mirror is not None  # flags are rewritten with the whole state below
        self.sync()
        return result

    def _control_fields(self) -> dict[str, str]:
        return {"desired_actors": str(self.desired_actors), "paused": "1" if self.paused else "0"}

    def _write(self, op: Callable[[RedisControlMirror], None]) -> None:
        if self._mirror is None:
            return
        if self._dirty:
            self.sync()
            return
        try:
            op(self._mirror)
        except REDIS_ERRORS as exc:
            log.warning("redis write failed (will resync): %s", exc)
            self._dirty = True

    def sync(self) -> bool:
        """Rewrites the whole state to Redis if it is dirty or Redis lost it; returns True when in sync."""
        if self._mirror is None:
            return True
        try:
            if self._dirty or not self._mirror.intact():
                with self._lock:
                    fields, actors = self._control_fields(), list(self._actors.values())
                self._mirror.write_all(fields, actors)
                self._dirty = False
        except REDIS_ERRORS as exc:
            log.warning("redis sync failed: %s", exc)
            self._dirty = True
            return False
        return True

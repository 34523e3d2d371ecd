"""Learner-side counters and sliding-window rates behind GET /status, /metrics and the GetStatus RPC.

`StatusTracker` is fed by the servicer and the training loop; `progress_sections` are the learning-progress
sections that the status document (`learner.service.status.document`) and the history points share.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learner.service.status.trends import HISTORY_POINTS, EpisodeWindow, EvalResult, HistoryRing, eval_section
from physhsi import metric_keys

_KEEP_SECONDS = 60.0


class RateWindow:
    """Events (time, amount) kept for 60 s; `rate(w)` is amount per second over the last `w` seconds."""

    def __init__(self, clock: Callable[[], float], start: float) -> None:
        self.clock = clock
        self._start = start
        self._events: deque[tuple[float, float]] = deque()

    def add(self, amount: float) -> None:
        """Records `amount` at the current time."""
        now = self.clock()
        self._events.append((now, float(amount)))
        while self._events and self._events[0][0] < now - _KEEP_SECONDS:
            self._events.popleft()

    def rate(self, window: float) -> float:
        """Returns amount/s over the last `window` s (over the elapsed time while younger than `window`)."""
        now = self.clock()
        span = min(window, max(now - self._start, 1e-3))
        return sum(a for t, a in self._events if t >= now - window) / span


@dataclass(kw_only=True)
class FragmentCounts:
    """What the service-wide `Totals` and each actor's `ActorStats` both count: fragments by admission
    outcome, and the transitions of the accepted ones. A reject is counted by `reject()`, under each
    one's published name (`fragments.rejected`, `actors[].rejects`)."""

    fragments_accepted: int = 0
    samples_accepted: int = 0
    duplicates: int = 0
    stale_dropped: int = 0
    rate_limited: int = 0

    def accept(self, samples: int) -> None:
        """Counts one fragment of `samples` transitions queued for training."""
        self.fragments_accepted += 1
        self.samples_accepted += samples

    def drop(self, kind: str, reason: str = "") -> None:
        """Counts one fragment not queued: `kind` duplicate | stale | rate_limited, anything else a reject
        (for `reason`, the message)."""
        if kind == "duplicate":
            self.duplicates += 1
        elif kind == "stale":
            self.stale_dropped += 1
        elif kind == "rate_limited":
            self.rate_limited += 1
        else:
            self.reject(reason)

    def reject(self, reason: str) -> None:
        """Counts one rejected fragment (`reason`: why)."""
        raise NotImplementedError


@dataclass
class ActorStats(FragmentCounts):
    """Runtime counters of one actor id (kept in memory only)."""

    window: RateWindow
    rejects: int = 0
    last_reject: str = ""
    policy_version: int = -1

    def reject(self, reason: str) -> None:
        """Counts one rejected fragment of this actor and keeps `reason` (at most 200 characters)."""
        self.rejects += 1
        self.last_reject = reason[:200]


@dataclass
class Totals(FragmentCounts):
    """Service-wide counters (the `fragments` section lists them in `metric_keys.FRAGMENT_OUTCOMES` order)."""

    fragments_received: int = 0
    rejected: int = 0
    malformed: int = 0  # requests that were not parseable protobuf (any RPC)
    core_dropped: int = 0
    samples_received: int = 0
    samples_trained: int = 0
    updates: int = 0
    last_update: dict[str, float] = field(default_factory=dict)
    last_checkpoint: dict[str, Any] | None = None
    task_reward_mean: float | None = None

    def reject(self, reason: str) -> None:
        """Counts one rejected fragment (the reason is kept per actor only)."""
        self.rejected += 1


class StatusTracker:
    """Thread-safe counters fed by the servicer and the training loop.

    `weight_version` returns the newest published weight version (the service passes its weight hub's);
    history points record it.
    """

    def __init__(
        self,
        clock: Callable[[], float] = time.time,
        weight_version: Callable[[], int] = lambda: -1,
        history_size: int = HISTORY_POINTS,
    ) -> None:
        self.clock = clock
        self.weight_version = weight_version
        self.lock = threading.Lock()
        self.started = clock()
        self.totals = Totals()
        self.window = RateWindow(clock, self.started)
        self.episodes = EpisodeWindow()
        self.last_eval: EvalResult | None = None
        self._history = HistoryRing(history_size)
        self._actors: dict[str, ActorStats] = {}

    def _actor(self, actor_id: str) -> ActorStats:
        if actor_id not in self._actors:
            self._actors[actor_id] = ActorStats(RateWindow(self.clock, self.clock()))
        return self._actors[actor_id]

    def received(self) -> None:
        """Counts one incoming fragment message (before validation)."""
        with self.lock:
            self.totals.fragments_received += 1

    def validated(self, samples: int) -> None:
        """Counts the `samples` (>= 1) transitions of a fragment that passed validation."""
        with self.lock:
            self.totals.samples_received += samples

    def malformed(self) -> None:
        """Counts one request whose bytes were not a parseable protobuf message."""
        with self.lock:
            self.totals.malformed += 1

    def forget(self, actor_id: str) -> None:
        """Drops the per-actor counters of `actor_id` (its registration expired)."""
        with self.lock:
            self._actors.pop(actor_id, None)

    def accepted(
        self,
        actor_id: str,
        samples: int,
        policy_version: int,
        task_reward_mean: float,
        episode_returns: np.ndarray | None = None,
        episode_successes: np.ndarray | None = None,
    ) -> None:
        """Counts a fragment queued for training, with the episodes it finished (returns/successes [E])."""
        with self.lock:
            if episode_returns is not None or episode_successes is not None:
                empty = np.zeros(0, np.float32)
                self.episodes.add(
                    empty if episode_returns is None else episode_returns,
                    empty if episode_successes is None else episode_successes,
                )
            t, a = self.totals, self._actor(actor_id)
            t.accept(samples)
            a.accept(samples)
            beta = 0.05  # EMA over ~20 fragments: a cheap running mean of the goal reward
            prev = t.task_reward_mean
            t.task_reward_mean = (
                task_reward_mean if prev is None else (1 - beta) * prev + beta * task_reward_mean
            )
            a.policy_version = policy_version
            a.window.add(samples)
            self.window.add(samples)

    def dropped(self, actor_id: str | None, kind: str, reason: str = "") -> None:
        """Counts a fragment that was not queued; `kind` is duplicate | stale | rejected | rate_limited.

        `actor_id` None (an invalid or unregistered id) counts in the totals only: no per-id entry.
        """
        with self.lock:
            self.totals.drop(kind, reason)
            if actor_id is not None:
                self._actor(actor_id).drop(kind, reason)

    def core_dropped(self) -> None:
        """Counts an accepted fragment that was not trained: too stale by the time it left the queue, or
        refused by the core's `ingest`."""
        with self.lock:
            self.totals.core_dropped += 1

    def updated(self, metrics: dict[str, float], samples: int) -> None:
        """Records one finished update and its metrics."""
        with self.lock:
            self.totals.updates += 1
            self.totals.samples_trained += samples
            self.totals.last_update = {k: float(v) for k, v in metrics.items()}
        self.record_history(min_interval_s=1.0)

    def eval_result(self, success_rate: float, trials: int) -> None:
        """Records the latest evaluation (success rate in [0, 1] over `trials` trials) and a history point.

        Raises DataError naming the argument that is out of range.
        """
        result = EvalResult.checked(success_rate, trials, self.clock())
        with self.lock:
            self.last_eval = result
        self.record_history(min_interval_s=0.0)

    def record_history(self, min_interval_s: float) -> bool:
        """Appends a history point unless the newest is younger than `min_interval_s`; returns True if added."""
        version = int(self.weight_version())  # outside the lock: the hub has its own
        with self.lock:
            now = self.clock()
            if not self._history.due(now, min_interval_s):
                return False
            self._history.add(_history_point(self, now, version), now)
        return True

    def history(self) -> list[dict[str, Any]]:
        """Returns the history points, oldest first (layout in docs/status-schema.md, GET /history)."""
        with self.lock:
            return self._history.points()

    def checkpointed(self, path: str, update: int) -> None:
        """Records the newest checkpoint."""
        with self.lock:
            self.totals.last_checkpoint = {"path": path, "time": self.clock(), "update": update}

    def actor_stats(self) -> dict[str, ActorStats]:
        """Returns a shallow copy of the per-actor stats."""
        with self.lock:
            return dict(self._actors)

    def actor_rates(self, window: float) -> dict[str, float]:
        """Returns actor id -> accepted transitions/s over the last `window` seconds."""
        with self.lock:  # the windows are appended to under this lock; iterating one unlocked can raise
            return {key: st.window.rate(window) for key, st in self._actors.items()}


def _pick(metrics: dict[str, float], key: str) -> float | None:
    """Returns metrics[key] (or its older name, `UPDATE_ALIASES`) as float; None where neither is there."""
    for name in (key, metric_keys.UPDATE_ALIASES.get(key)):
        if name is not None and name in metrics:
            return float(metrics[name])
    return None


def _from_update(last: dict[str, float]) -> dict[str, dict[str, float | None]]:
    """Returns the status sections' fields taken from the last update (`metric_keys.FROM_UPDATE`).

    {section: {field: value or None where the last update did not report it}}.
    """
    sections: dict[str, dict[str, float | None]] = {}
    for key, path in metric_keys.FROM_UPDATE.items():
        section, name = path.split(".")
        sections.setdefault(section, {})[name] = _pick(last, key)
    return sections


def progress_sections(tracker: StatusTracker) -> dict[str, Any]:
    """Returns the learning-progress sections shared by the status document and history points.

    The caller holds `tracker.lock` (the rate windows and the episode window are not locked themselves).
    """
    t = tracker.totals
    fields = _from_update(t.last_update)
    if not t.last_update:  # before the first update: the running mean of the fragments' goal reward
        fields["rewards"]["task_mean"] = t.task_reward_mean
    return {
        "per_second_10s": round(tracker.window.rate(10.0), 3),
        "per_second_60s": round(tracker.window.rate(60.0), 3),
        "rewards": fields["rewards"],
        "discriminator": fields["discriminator"],
        "episodes": {**tracker.episodes.section(), **fields["episodes"]},
        "ppo": fields["ppo"],
        "eval": eval_section(tracker.last_eval),
    }


# The `episodes` fields of a history point (the window's success rate and the last update's fields).
_HISTORY_EPISODES = (
    "success_rate",
    *(path.split(".")[1] for path in metric_keys.FROM_UPDATE.values() if path.startswith("episodes.")),
)


def _history_point(tracker: StatusTracker, now: float, weight_version: int) -> dict[str, Any]:
    """Returns one compact history point: a subset of the status document with the same field paths.

    The caller holds `tracker.lock`.
    """
    t, p = tracker.totals, progress_sections(tracker)
    return {
        "time": now,
        "weight_version": weight_version,
        "updates": t.updates,
        "samples": {
            "received": t.samples_received,
            "trained": t.samples_trained,
            "per_second_10s": p["per_second_10s"],
        },
        "rewards": p["rewards"],
        "discriminator": p["discriminator"],
        "episodes": {key: p["episodes"][key] for key in _HISTORY_EPISODES},
        "ppo": p["ppo"],
        "eval": {"success_rate": p["eval"]["success_rate"]},
    }

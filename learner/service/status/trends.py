"""Learning-progress state behind the status document's `episodes` and `eval` sections and GET /history.

Plain containers without locking: `learner.service.status.tracker.StatusTracker` owns them and holds its lock around
every call.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from physhsi.errors import DataError

EPISODE_WINDOW = 200  # finished episodes behind episodes.return_mean / success_rate
HISTORY_POINTS = 2000  # newest history points kept (about 33 min at one point per second)


class EpisodeWindow:
    """Counts finished episodes and keeps the returns and successes of the newest `size` of them."""

    def __init__(self, size: int = EPISODE_WINDOW) -> None:
        self.finished = 0
        self._returns: deque[float] = deque(maxlen=size)
        self._successes: deque[float] = deque(maxlen=size)

    def add(self, returns: np.ndarray, successes: np.ndarray) -> None:
        """Records the episodes one fragment finished: returns [E] (sum of goal reward), successes [E] 0/1.

        The two vectors are windowed separately because the wire format does not force equal lengths; the
        actors always send them paired.
        """
        r = np.asarray(returns, np.float64).reshape(-1)
        s = np.asarray(successes, np.float64).reshape(-1)
        self.finished += int(r.size)
        size = self._returns.maxlen or 0
        self._returns.extend(r[-size:].tolist())
        self._successes.extend((s[-size:] >= 0.5).astype(np.float64).tolist())

    def section(self) -> dict[str, Any]:
        """Returns {finished, window, return_mean, success_rate}; the means are None before any episode."""
        return {
            "finished": self.finished,
            "window": len(self._returns),
            "return_mean": float(np.mean(self._returns)) if self._returns else None,
            "success_rate": float(np.mean(self._successes)) if self._successes else None,
        }


@dataclass(frozen=True)
class EvalResult:
    """One evaluation reported by the driver: success rate in [0, 1] over `trials` trials, at `time`."""

    success_rate: float
    trials: int
    time: float

    @classmethod
    def checked(cls, success_rate: float, trials: int, time: float) -> EvalResult:
        """Returns the result; raises DataError naming the argument that is out of range."""
        rate = float(success_rate)
        if not 0.0 <= rate <= 1.0:  # also rejects NaN
            raise DataError(f"eval_result 'success_rate': expected a value in [0, 1], got {success_rate!r}")
        if isinstance(trials, bool) or int(trials) != trials or int(trials) < 1:
            raise DataError(f"eval_result 'trials': expected a positive integer, got {trials!r}")
        return cls(rate, int(trials), float(time))


def eval_section(result: EvalResult | None) -> dict[str, Any]:
    """Returns {success_rate, trials, time} of `result`, all None when no evaluation was reported."""
    if result is None:
        return {"success_rate": None, "trials": None, "time": None}
    return {"success_rate": result.success_rate, "trials": result.trials, "time": result.time}


class HistoryRing:
    """The newest `size` history points, oldest first, added at most once per `min_interval_s` seconds."""

    def __init__(self, size: int = HISTORY_POINTS) -> None:
        self._points: deque[dict[str, Any]] = deque(maxlen=size)
        self.last_time = float("-inf")

    def due(self, now: float, min_interval_s: float) -> bool:
        """Returns True when the newest point is at least `min_interval_s` seconds older than `now`."""
        return now - self.last_time >= min_interval_s

    def add(self, point: dict[str, Any], now: float) -> None:
        """Appends `point` (dropping the oldest when full) and remembers `now` as its time."""
        self._points.append(point)
        self.last_time = now

    def points(self) -> list[dict[str, Any]]:
        """Returns a copy of the kept points, oldest first."""
        return list(self._points)

"""The paper's evaluation metrics (section 7.1) as pure functions, with 95% confidence intervals.

Success definitions (distances in metres, world frame):
  sit   : hip (pelvis) within 0.20 m of the sit target
  lie   : hip within 0.30 m of the hip target AND head within 0.30 m of the head target
  carry : box centre within 0.20 m of the box target
A trial fails if its criterion is not met within the time limit (20 s). Execution time is the time of the
first successful step; precision is the distance(s) to the target(s) at that step (lie: mean of hip and
head distances). Execution time and precision are averaged over successful trials only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

SIT_THRESHOLD = 0.20
LIE_THRESHOLD = 0.30
CARRY_THRESHOLD = 0.20
TIME_LIMIT_S = 20.0
Z95 = 1.959963984540054

# Hassan et al. 2023, Table 1 (success %, execution time s, precision cm) and Table 2 (success % perturbed).
PAPER_TABLE1: dict[str, tuple[float, float, float]] = {
    "sit": (90.4, 5.0, 6.7),
    "lie": (90.2, 6.3, 13.4),
    "carry": (94.3, 9.1, 8.3),
    "carry_weights": (97.2, 8.7, 10.3),
}
PAPER_TABLE2: dict[str, float] = {"sit": 87.5, "lie": 82.0, "carry": 89.4}


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float), axis=-1))


def sit_success(hip: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns (success [N] bool, precision [N] m) for hip positions [N,3] vs sit targets [N,3]."""
    d = _dist(hip, target)
    return d <= SIT_THRESHOLD, d


def lie_success(
    hip: np.ndarray, head: np.ndarray, hip_target: np.ndarray, head_target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (success [N] bool, precision [N] m = mean of hip and head distances); inputs [N,3]."""
    d_hip, d_head = _dist(hip, hip_target), _dist(head, head_target)
    return (d_hip <= LIE_THRESHOLD) & (d_head <= LIE_THRESHOLD), 0.5 * (d_hip + d_head)


def carry_success(box: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns (success [N] bool, precision [N] m) for box centres [N,3] vs box targets [N,3]."""
    d = _dist(box, target)
    return d <= CARRY_THRESHOLD, d


@dataclass(frozen=True)
class TrialResult:
    """One evaluation trial: success, time of first success (s) and precision there (m); `fell` when a
    failure termination (fall, dropped box) ended it before any success, and `survival_s`, the time until
    that failure (the trial's time limit when it did not fail; NaN when unknown). `start_distance_m` and
    `closest_distance_m` are the success criterion's distance (sit: hip to sit target, m) at the start and
    the smallest reached before the trial ended: how far a policy that does not succeed got."""

    success: bool
    time_s: float = math.nan
    precision_m: float = math.nan
    fell: bool = False
    survival_s: float = math.nan
    start_distance_m: float = math.nan
    closest_distance_m: float = math.nan


class FirstSuccessTracker:
    """Tracks, per environment, the first step at which the success criterion held.

    `update(success [N], precision [N], t_s)` is called every control step; `results()` returns one
    TrialResult per environment.
    """

    def __init__(self, num: int) -> None:
        self.time_s = np.full(num, np.nan)
        self.precision_m = np.full(num, np.nan)

    def update(self, success: np.ndarray, precision: np.ndarray, t_s: float) -> None:
        """Records time and precision for envs that succeed now for the first time."""
        new = np.asarray(success, bool) & np.isnan(self.time_s)
        self.time_s[new] = t_s
        self.precision_m[new] = np.asarray(precision, float)[new]

    def results(self) -> list[TrialResult]:
        """Returns the trial results so far (unsuccessful trials have NaN time and precision)."""
        return [
            TrialResult(bool(not math.isnan(t)), float(t), float(p))
            for t, p in zip(self.time_s, self.precision_m, strict=True)
        ]


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """Returns the 95% Wilson score interval (low, high) for a binomial proportion, in [0, 1]."""
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denom = 1 + Z95**2 / trials
    centre = (p + Z95**2 / (2 * trials)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / trials + Z95**2 / (4 * trials**2)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """Returns (mean, low, high): the mean and its 95% normal-approximation interval; NaNs if empty."""
    x = np.asarray(values, float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if x.size == 1:
        return (mean, mean, mean)
    half = Z95 * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (mean, mean - half, mean + half)


def summarize(results: Sequence[TrialResult]) -> dict[str, Any]:
    """Returns the metrics JSON: success_rate (0-1), execution_time_s, precision_m, trials, and `*_ci95`."""
    wins = [r for r in results if r.success]
    rate = len(wins) / len(results) if results else math.nan
    t_mean, t_lo, t_hi = mean_interval([r.time_s for r in wins])
    p_mean, p_lo, p_hi = mean_interval([r.precision_m for r in wins])
    return {
        "trials": len(results),
        "successes": len(wins),
        "success_rate": rate,
        "success_rate_ci95": list(wilson_interval(len(wins), len(results))),
        "execution_time_s": t_mean,
        "execution_time_s_ci95": [t_lo, t_hi],
        "precision_m": p_mean,
        "precision_m_ci95": [p_lo, p_hi],
        **_survival(results),
    }


def _median(values: Sequence[float]) -> float:
    kept = [v for v in values if not math.isnan(v)]
    return float(np.median(kept)) if kept else math.nan


def _survival(results: Sequence[TrialResult]) -> dict[str, Any]:
    """Returns fall_rate (0-1, Wilson CI), the mean / median survival_s (s), and the median start and
    closest distance to the target (m) with the median approach (start - closest, m)."""
    falls = sum(r.fell for r in results)
    times = [r.survival_s for r in results if not math.isnan(r.survival_s)]
    return {
        "fall_rate": falls / len(results) if results else math.nan,
        "fall_rate_ci95": list(wilson_interval(falls, len(results))),
        "survival_s": float(np.mean(times)) if times else math.nan,
        "survival_s_median": _median(times),
        "start_distance_m_median": _median([r.start_distance_m for r in results]),
        "closest_distance_m_median": _median([r.closest_distance_m for r in results]),
        "approach_m_median": _median([r.start_distance_m - r.closest_distance_m for r in results]),
    }


def outcome_line(summary: dict[str, Any]) -> str:
    """Returns one line of falls, survival and approach of a `summarize` result (what a policy that does
    not succeed yet did)."""
    lo, hi = summary["fall_rate_ci95"]
    return (
        f"falls {_fmt(summary['fall_rate'], 100)}% [{_fmt(lo, 100)}, {_fmt(hi, 100)}], "
        f"survival median {_fmt(summary['survival_s_median'])} s (mean {_fmt(summary['survival_s'])} s), "
        f"closest to the target median {_fmt(summary['closest_distance_m_median'], digits=2)} m "
        f"(from {_fmt(summary['start_distance_m_median'], digits=2)} m at the start)"
    )


def _fmt(x: float, scale: float = 1.0, digits: int = 1) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x * scale:.{digits}f}"


def markdown_table(task: str, summary: dict[str, Any], perturbed: bool = False) -> str:
    """Returns a Markdown table of `summary` beside the paper's Table 1 (or Table 2 when perturbed)."""
    rate_lo, rate_hi = summary["success_rate_ci95"]
    ours_rate = f"{_fmt(summary['success_rate'], 100)} [{_fmt(rate_lo, 100)}, {_fmt(rate_hi, 100)}]"
    time_s = _fmt(summary["execution_time_s"])
    prec_cm = _fmt(summary["precision_m"], 100)
    lines = [
        "| | trials | success rate (%) [95% CI] | execution time (s) | precision (cm) |",
        "|---|---|---|---|---|",
    ]
    lines.append(
        f"| physhsi ({task}{', perturbed' if perturbed else ''}) | {summary['trials']} | {ours_rate} | {time_s} | {prec_cm} |"
    )
    if perturbed and task in PAPER_TABLE2:
        lines.append(f"| paper Table 2 ({task}) | 4096 | {PAPER_TABLE2[task]:.1f} | | |")
    elif task in PAPER_TABLE1:
        rate, t, p = PAPER_TABLE1[task]
        lines.append(f"| paper Table 1 ({task}) | 4096 | {rate:.1f} | {t:.1f} | {p:.1f} |")
    lines += ["", f"physhsi: {outcome_line(summary)}"]
    return "\n".join(lines)

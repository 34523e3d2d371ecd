"""Success definitions at known distances, first-success tracking and confidence intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from physhsi.evaluation.metrics import (
    FirstSuccessTracker,
    TrialResult,
    carry_success,
    lie_success,
    markdown_table,
    mean_interval,
    sit_success,
    summarize,
    wilson_interval,
)


def _at(d: float, axis: int = 0) -> np.ndarray:
    p = np.zeros(3)
    p[axis] = d
    return p


@pytest.mark.parametrize(("d", "ok"), [(0.0, True), (0.199, True), (0.2, True), (0.201, False), (1.0, False)])
def test_sit_threshold_is_20cm(d: float, ok: bool) -> None:
    success, prec = sit_success(_at(d, 1)[None], np.zeros((1, 3)))
    assert bool(success[0]) is ok and prec[0] == pytest.approx(d)


def test_lie_needs_hip_and_head_within_30cm() -> None:
    zero = np.zeros((4, 3))
    hip = np.array([_at(0.29), _at(0.31), _at(0.1), _at(0.0)])
    head = np.array([_at(0.29, 2), _at(0.0), _at(0.31), _at(0.0)])
    success, prec = lie_success(hip, head, zero, zero)
    assert success.tolist() == [True, False, False, True]
    assert prec[0] == pytest.approx(0.29) and prec[1] == pytest.approx(0.155)


def test_carry_threshold_is_20cm_in_3d() -> None:
    box = np.array([[0.12, 0.12, 0.12], [0.1, 0.1, 0.1]])  # 0.208 m and 0.173 m away
    success, _ = carry_success(box, np.zeros((2, 3)))
    assert success.tolist() == [False, True]


def test_first_success_keeps_the_first_time_and_precision() -> None:
    tracker = FirstSuccessTracker(3)
    tracker.update(np.array([False, True, False]), np.array([0.5, 0.1, 0.5]), 1.0)
    tracker.update(np.array([True, True, False]), np.array([0.15, 0.05, 0.5]), 2.0)
    res = tracker.results()
    assert res[0] == TrialResult(True, 2.0, 0.15)
    assert res[1] == TrialResult(True, 1.0, 0.1)
    assert not res[2].success and math.isnan(res[2].time_s)


def test_wilson_interval_contains_rate_and_shrinks_with_trials() -> None:
    lo, hi = wilson_interval(90, 100)
    assert lo < 0.9 < hi
    lo2, hi2 = wilson_interval(900, 1000)
    assert hi2 - lo2 < hi - lo
    assert wilson_interval(0, 10)[0] == pytest.approx(0.0, abs=1e-12)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_mean_interval_matches_normal_approximation() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, size=400)
    mean, lo, hi = mean_interval(x.tolist())
    assert mean == pytest.approx(x.mean())
    assert hi - lo == pytest.approx(2 * 1.96 * x.std(ddof=1) / 20, rel=1e-3)


def test_summary_averages_over_successes_only() -> None:
    results = [TrialResult(True, 4.0, 0.1), TrialResult(True, 6.0, 0.05), TrialResult(False)]
    s = summarize(results)
    assert s["trials"] == 3 and s["success_rate"] == pytest.approx(2 / 3)
    assert s["execution_time_s"] == pytest.approx(5.0) and s["precision_m"] == pytest.approx(0.075)
    table = markdown_table("sit", s)
    assert "paper Table 1 (sit)" in table and "90.4" in table and "66.7" in table
    assert "paper Table 2" in markdown_table("sit", s, perturbed=True)


def test_summary_reports_falls_and_survival_time() -> None:
    results = [
        TrialResult(True, 4.0, 0.1, survival_s=20.0),
        TrialResult(False, fell=True, survival_s=1.5),
        TrialResult(False, fell=True, survival_s=2.5),
        TrialResult(False, survival_s=20.0),
    ]
    out = summarize(results)
    assert out["fall_rate"] == 0.5
    assert out["survival_s"] == pytest.approx(11.0) and out["survival_s_median"] == pytest.approx(11.25)
    lo, hi = out["fall_rate_ci95"]
    assert lo < 0.5 < hi


def test_summary_reports_the_approach_of_trials_that_do_not_succeed() -> None:
    results = [
        TrialResult(False, start_distance_m=5.0, closest_distance_m=1.0),
        TrialResult(False, start_distance_m=3.0, closest_distance_m=3.0),
        TrialResult(False, start_distance_m=8.0, closest_distance_m=2.0),
    ]
    out = summarize(results)
    assert out["start_distance_m_median"] == 5.0 and out["closest_distance_m_median"] == 2.0
    assert out["approach_m_median"] == 4.0
    assert "closest to the target median 2.00 m (from 5.00 m" in markdown_table("sit", out)

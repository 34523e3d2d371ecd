"""Task rewards at known configurations: at the target, far away walking towards it, moving away."""

from __future__ import annotations

import numpy as np
import pytest

from physhsi import geometry as geo
from physhsi.envs import rewards

DT = 1.0 / 30.0


def _facing(yaw: float) -> np.ndarray:
    return geo.yaw_quat(np.array([yaw]))


def _sit(root, prev, yaw=0.0, obj=(5.0, 0.0, 0.0), tar=(5.0, 0.0, 0.55)) -> float:
    return float(
        rewards.sit_reward(
            rewards.Approach(
                np.array([root], float), np.array([prev], float), _facing(yaw), np.array([obj]), DT
            ),
            np.array([tar], float),
        )[0]
    )


def test_sit_at_target_is_max() -> None:
    assert _sit((5.0, 0.0, 0.55), (5.0, 0.0, 0.55)) == pytest.approx(1.0)
    assert _sit((5.0, 0.3, 0.55), (5.0, 0.3, 0.55)) < 0.8  # 30 cm off: near term drops


def test_sit_far_velocity_term() -> None:
    step = 1.5 * DT  # exactly the target speed towards the object, facing it
    toward = _sit((0.0 + step, 0, 0.9), (0.0, 0, 0.9))
    standing = _sit((0.0, 0, 0.9), (0.0, 0, 0.9))
    away = _sit((-step, 0, 0.9), (0.0, 0, 0.9))
    assert toward - standing == pytest.approx(0.3 * 0.4, abs=1e-3)  # full velocity term (weight 0.3*0.4)
    assert away == pytest.approx(standing, abs=1e-3)  # moving away earns no velocity term
    slow = _sit((0.5 * step, 0, 0.9), (0.0, 0, 0.9))
    assert standing < slow < toward
    # facing away loses the 0.1 facing term
    assert _sit((0.0, 0, 0.9), (0.0, 0, 0.9), yaw=np.pi) == pytest.approx(standing - 0.3 * 0.1, abs=1e-6)


def test_far_term_saturates_near_object() -> None:
    far = rewards.far_reward(
        rewards.Approach(
            np.array([[4.6, 0, 0.9]]), np.array([[4.6, 0, 0.9]]), _facing(np.pi), np.array([[5.0, 0, 0]]), DT
        )
    )
    assert far[0] == 1.0


def _lie(root, head, hip_t=(0.0, 0.0, 0.6), head_t=(0.45, 0.0, 0.6)) -> float:
    root = np.array([root], float)
    return float(
        rewards.lie_reward(
            rewards.Approach(root, root, _facing(0.0), np.array([[0.0, 0.0, 0.0]]), DT),
            head_pos=np.array([head], float),
            hip_target=np.array([hip_t], float),
            head_target=np.array([head_t], float),
        )[0]
    )


def test_lie_stages() -> None:
    lying = _lie((0, 0, 0.6), (0.45, 0, 0.6))
    sitting = _lie((0, 0, 0.6), (0.0, 0.0, 1.1))  # hip on target, head upright
    head_only = _lie((3.0, 0, 0.9), (0.45, 0, 0.6))  # head at target but hip far: gated off
    assert lying == pytest.approx(1.0)
    assert 0.7 <= sitting < lying
    assert head_only < 0.35


def _carry(root, prev_root, box, prev_box, hands=None, tar=(6.0, 0.0, 0.15)) -> float:
    box = np.array([box], float)
    hands = np.repeat(box[:, None], 2, axis=1) if hands is None else np.array([hands], float)
    return float(
        rewards.carry_reward(
            root_pos=np.array([root], float),
            prev_root_pos=np.array([prev_root], float),
            hand_pos=hands,
            box_pos=box,
            prev_box_pos=np.array([prev_box], float),
            box_rest_z=np.array([0.15]),
            target=np.array([tar], float),
            dt=DT,
        )[0]
    )


def test_carry_terms() -> None:
    step = 1.5 * DT
    # walking to a box 3 m away at target speed: only the walk term (0.2) plus tiny carry_pos
    walk = _carry((step, 0, 0.9), (0, 0, 0.9), (3.0, 0, 0.15), (3.0, 0, 0.15), hands=[[0, 0, 0.8]] * 2)
    assert walk == pytest.approx(0.2, abs=0.01)
    # carrying: box held high, moving towards the target at target speed
    held = _carry((2.0 + step, 0, 0.9), (2.0, 0, 0.9), (2.3 + step, 0, 0.8), (2.3, 0, 0.8))
    assert held == pytest.approx(0.6, abs=0.01)  # walk + handheld + carry_vel
    # kicking the box along the floor at the same speed does not earn carry_vel
    kicked = _carry(
        (2.0 + step, 0, 0.9), (2.0, 0, 0.9), (2.3 + step, 0, 0.15), (2.3, 0, 0.15), hands=[[2, 0, 0.8]] * 2
    )
    assert kicked < 0.45
    # box put down on the target
    done = _carry((5.5, 0, 0.9), (5.5, 0, 0.9), (6.0, 0, 0.15), (6.0, 0, 0.15), hands=[[6.0, 0, 0.15]] * 2)
    assert done == pytest.approx(1.0)


def test_success_tests() -> None:
    p = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    t = np.array([[0.0, 0.1, 0.5], [0.0, 0.25, 0.5]])
    assert rewards.sit_success(p, t).tolist() == [True, False]
    assert rewards.lie_success(p, p, t, t).tolist() == [True, True]
    assert rewards.lie_success(p, p + np.array([0, 0, 0.4]), t, t).tolist() == [False, False]
    assert rewards.carry_success(p, t).tolist() == [True, False]


def test_progress_term_pays_slow_steps_linearly() -> None:
    """With progress_weight, 0.3 m/s towards the goal earns 0.2 of the linear term; the paper's far
    reward pays almost nothing for it; moving away earns no progress; the result stays in [0, 1]."""
    goal = np.array([[5.0, 0, 0]])
    prev = np.array([[0.0, 0, 0.9]])

    def far(speed: float, weight: float) -> float:
        pos = prev + np.array([[speed * DT, 0, 0]])
        return float(rewards.far_reward(rewards.Approach(pos, prev, _facing(0.0), goal, DT, 1.5, weight))[0])

    paper_gain = far(0.3, 0.0) - far(0.0, 0.0)
    shaped_gain = far(0.3, 1.0) - far(0.0, 1.0)
    assert paper_gain < 0.03  # 0.4 exp(-2 (1.5 - 0.3)^2) = 0.022
    assert shaped_gain == pytest.approx(0.5 * (0.2 + paper_gain), abs=1e-3)
    assert far(-0.3, 1.0) == pytest.approx(0.5 * far(-0.3, 0.0), abs=1e-6)
    assert 0.0 <= far(5.0, 3.0) <= 1.0

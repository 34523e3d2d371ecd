"""The tracking term of reference-start episodes: its reward shape and its clip-time lookup."""

import numpy as np

from physhsi import features
from physhsi.envs.tracking import ReferenceTracks, tracking_reward


def _features(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 0.3, (n, features.STATE_DIM)).astype(np.float32)


def test_identical_states_earn_one_and_errors_earn_less() -> None:
    ref = _features(8, 0)
    assert np.allclose(tracking_reward(ref, ref), 1.0)
    off = [tracking_reward(ref + d, ref) for d in (0.01, 0.05, 0.2)]
    assert np.all(off[0] < 1.0) and np.all(off[1] < off[0]) and np.all(off[2] < off[1])
    assert np.all(off[2] >= 0.0)


def test_object_features_do_not_count() -> None:
    ref = _features(4, 1)
    moved = ref.copy()
    moved[:, features.OBJ_POS.start :] += 5.0  # the object is the task's business, not the clip's
    assert np.allclose(tracking_reward(moved, ref), 1.0)


def test_lookup_follows_the_clip_and_stops_at_its_end() -> None:
    feats = np.arange(10, dtype=np.float32)[:, None] * np.ones((1, features.STATE_DIM), np.float32)
    last = np.array([3] * 4 + [9] * 6)  # clip 0 = frames 0-3, clip 1 = frames 4-9
    tracks = ReferenceTracks(feats, last)
    ref, valid = tracks.lookup(np.array([1, 1, 5, -1]), np.array([2, 3, 4, 0]))
    assert valid.tolist() == [True, False, True, False]
    assert ref[0, 0] == 3.0 and ref[2, 0] == 9.0
    bonus = tracks.bonus(0.5, ref, np.array([1, 1, 5, -1]), np.array([2, 3, 4, 0]))
    assert bonus.dtype == np.float32
    assert np.isclose(bonus[0], 0.5) and bonus[1] == 0.0 and np.isclose(bonus[2], 0.5) and bonus[3] == 0.0

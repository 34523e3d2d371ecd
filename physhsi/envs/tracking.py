"""A DeepMimic-style tracking term for reference-start episodes (a departure from the paper, off by default).

The paper rewards style only through the discriminator. On a 2-core budget the discriminator separates
even PD-tracked demos from demos (issue 12: 0.99), so its reward says little about *how* to stay up. An
episode that starts from a clip frame (RSI) has a concrete answer: the clip's own next frames. This term
pays for matching them, as DeepMimic's imitation reward does, for as long as the clip lasts; episodes from
the default start, and steps past the clip's end, get none. It is computed on the 105-D character part
of the state features (`physhsi.features`), so it is heading-invariant and needs no phase input.

    r_track = 0.5 exp(-1 |Δ joint rot|^2) + 0.05 exp(-0.1 |Δ dof vel|^2) + 0.2 exp(-40 |Δ key pos|^2)
            + 0.15 exp(-20 Δh^2 - 2 |Δ root rot|^2) + 0.1 exp(-2 |Δ root lin vel|^2)          in [0, 1]

(weights and scales as DeepMimic's pose / velocity / end-effector / root terms, with joint rotations as
tan-norm 6-vectors: |Δ|^2 of two unit columns is about 2 theta^2 for a small angle theta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physhsi.features import DOF_VEL, JOINT_ROT, KEY_POS, ROOT_HEIGHT, ROOT_LINVEL, ROOT_ROT


def tracking_reward(agent: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Returns the tracking reward [M] in [0, 1] of agent state features [M, >=105] against the
    reference clip's features [M, >=105] at the same time (1 = identical character state)."""
    a = np.asarray(agent, np.float64)
    r = np.asarray(ref, np.float64)

    def sq(s: slice) -> np.ndarray:
        return np.sum((a[:, s] - r[:, s]) ** 2, axis=1)

    pose = np.exp(-1.0 * sq(JOINT_ROT))
    vel = np.exp(-0.1 * sq(DOF_VEL))
    key = np.exp(-40.0 * sq(KEY_POS))
    root = np.exp(-20.0 * sq(ROOT_HEIGHT) - 2.0 * sq(ROOT_ROT))
    root_vel = np.exp(-2.0 * sq(ROOT_LINVEL))
    return 0.5 * pose + 0.05 * vel + 0.2 * key + 0.15 * root + 0.1 * root_vel


@dataclass(frozen=True)
class ReferenceTracks:
    """The motion library's per-frame state features, for looking up where a reference start's clip is
    after k control steps. features [G, 114] (G = frames of all clips, at the control rate); last [G],
    the global index of the last frame of each frame's clip."""

    features: np.ndarray
    last: np.ndarray

    def lookup(self, start: np.ndarray, elapsed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Returns (reference features [M, 114], valid [M] bool) for episodes that started at global
        frames `start` [M] (-1 = not a reference start) and have run `elapsed` [M] control steps; valid is
        False for default starts and once the clip has ended (the features there are the clip's last)."""
        start = np.asarray(start, np.int64)
        frame = start + np.asarray(elapsed, np.int64)
        from_clip = start >= 0
        safe_start = np.where(from_clip, start, 0)
        last = self.last[safe_start]
        valid = from_clip & (frame <= last)
        frame = np.where(valid, frame, np.where(from_clip, last, 0))
        return self.features[frame], valid

    def bonus(self, weight: float, state: np.ndarray, start: np.ndarray, elapsed: np.ndarray) -> np.ndarray:
        """Returns weight x tracking reward [M] float32 where the reference is valid, else 0."""
        ref, valid = self.lookup(start, elapsed)
        return (weight * valid * tracking_reward(state, ref)).astype(np.float32)

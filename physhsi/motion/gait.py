"""Procedural walking: footstep schedule from a pelvis trajectory, planted feet, swing arcs and leg IK.

Footholds are fixed while a foot is in stance (so planted feet never slide): each stance foot sits at the
pelvis position of its mid-stance time plus a lateral offset, with that time's heading. A swing foot first
rises, then travels (smoothstep) and lands; the pelvis is lowered wherever a straight leg could not reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physhsi import geometry as geo
from physhsi.humanoid import constants
from physhsi.motion import ik

ANKLE_Z = 0.0505  # m, foot body origin height when the foot is flat on the floor (box bottom 0.05 below)
STANCE_WIDTH = 0.10  # m, lateral offset of each foot from the pelvis centre line
SIDES = ("right", "left")


def smoothstep(x: np.ndarray) -> np.ndarray:
    """Returns the C1 ease 3x^2 - 2x^3 of `x` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass
class Track:
    """A kinematic segment: `root_pos` [T, 3], `root_quat` [T, 4], `dof` [T, 28] and the feet:
    `feet_pos` [T, 2, 3] (ankle targets, sides right, left), `feet_yaw` [T, 2], `planted` [T, 2] bool."""

    root_pos: np.ndarray
    root_quat: np.ndarray
    dof: np.ndarray
    feet_pos: np.ndarray
    feet_yaw: np.ndarray
    planted: np.ndarray

    @property
    def frames(self) -> int:
        """Returns T."""
        return int(self.root_pos.shape[0])

    @staticmethod
    def concat(tracks: list[Track]) -> Track:
        """Returns the tracks joined in time."""
        return Track(*[np.concatenate([getattr(t, f) for t in tracks]) for f in Track.__dataclass_fields__])


def stance_feet(xy: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns standing ankle targets [2, 3] and yaws [2] around pelvis ground point `xy` [2]."""
    lat = np.array([-np.sin(yaw), np.cos(yaw)])
    pos = np.array([[*(xy + s * STANCE_WIDTH * lat), ANKLE_Z] for s in (-1.0, 1.0)])
    return pos, np.array([yaw, yaw])


def step_schedule(t_a: float, t_b: float, step_time: float, first: int = 0) -> list[tuple[int, float, float]]:
    """Returns [(side, lift-off s, touch-down s)] alternating sides from `first`, the last landing at t_b."""
    n = max(2, round((t_b - t_a) / step_time - 0.8) + 1)
    h = (t_b - t_a) / (n - 1 + 0.8)
    return [((first + i) % 2, t_a + i * h, t_a + i * h + 0.8 * h) for i in range(n)]


def _foot_tracks(
    t: np.ndarray, xy: np.ndarray, yaw: np.ndarray, steps: list[tuple[int, float, float]], lift: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns ankle targets [T, 2, 3], yaws [T, 2] and planted flags [T, 2] for the step schedule."""
    feet = np.zeros((t.size, 2, 3))
    fyaw = np.zeros((t.size, 2))
    planted = np.ones((t.size, 2), dtype=bool)
    start_pos, start_yaw = stance_feet(xy[0], float(yaw[0]))
    for side in (0, 1):
        mine = [(a, b) for s, a, b in steps if s == side]
        lifts = [a for a, _ in mine] + [t[-1]]
        prev_p, prev_y = start_pos[side], start_yaw[side]
        feet[:, side], fyaw[:, side] = prev_p, prev_y
        for k, (a, b) in enumerate(mine):
            mid = 0.5 * (b + min(lifts[k + 1], t[-1]))
            i = int(np.clip(np.searchsorted(t, mid), 0, t.size - 1))
            p, y = stance_feet(xy[i], float(yaw[i]))
            new_p, new_y = p[side], y[side]
            new_y = prev_y + np.angle(np.exp(1j * (new_y - prev_y)))  # shortest turn
            s = (t - a) / (b - a)
            swing = (s > 0) & (s < 1)
            u = smoothstep((s - 0.12) / 0.76)[swing]
            feet[swing, side] = prev_p + u[:, None] * (new_p - prev_p)
            feet[swing, side, 2] = ANKLE_Z + lift * np.sin(np.pi * s[swing])
            fyaw[swing, side] = prev_y + u * (new_y - prev_y)
            planted[swing, side] = False
            feet[s >= 1, side], fyaw[s >= 1, side] = new_p, new_y
            prev_p, prev_y = new_p, new_y
    return feet, fyaw, planted


def legs_to(track: Track) -> None:
    """Solves both legs of `track` (in place) for its feet targets and yaws (feet flat)."""
    for side, name in enumerate(SIDES):
        fq = geo.yaw_quat(track.feet_yaw[:, side])
        ik.solve_leg(track.dof, track.root_pos, track.root_quat, name, track.feet_pos[:, side], fq)


def lower_to_reach(root_pos: np.ndarray, root_quat: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """Returns `root_pos` [T, 3] with z lowered (smoothly) where the legs could not reach `feet` [T, 2, 3]."""
    zmax = ik.max_pelvis_height(root_pos[:, :2], root_quat, [feet[:, 0], feet[:, 1]])
    z = np.minimum(root_pos[:, 2], zmax)
    k = np.hanning(9)
    smooth = np.convolve(np.pad(z, 4, mode="edge"), k / k.sum(), mode="valid")
    out = root_pos.copy()
    out[:, 2] = np.minimum(smooth, zmax)
    return out


def walk(
    fps: float,
    xy: np.ndarray,
    yaw: np.ndarray,
    height: float,
    window: tuple[float, float],
    step_time: float = 0.5,
    lift: float = 0.09,
) -> Track:
    """Returns a walking segment following pelvis ground path `xy` [T, 2] and heading `yaw` [T] (rad) at
    `fps`; steps happen inside `window` (s), feet stand still outside it. Pelvis height `height` (m), lowered
    where needed for reach; arms swing against the legs."""
    t = np.arange(xy.shape[0]) / fps
    steps = step_schedule(window[0], window[1], step_time)
    feet, fyaw, planted = _foot_tracks(t, xy, yaw, steps, lift)
    speed = np.linalg.norm(np.gradient(xy, 1.0 / fps, axis=0), axis=1)
    quat = geo.quat_mul(geo.yaw_quat(yaw), geo.quat_from_axis_angle(np.array([0, 1.0, 0]), 0.06 * speed))
    root = np.concatenate([xy, np.full((t.size, 1), height)], axis=1)
    root = lower_to_reach(root, quat, feet)
    dof = np.zeros((t.size, constants.NUM_DOFS))
    track = Track(root, quat, dof, feet, fyaw, planted)
    legs_to(track)
    rest_arms(track.dof)
    # arms swing opposite to the legs: a foot ahead of the pelvis swings its own arm back
    fwd = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    for side, name in enumerate(SIDES):
        ahead = np.sum((feet[:, side, :2] - xy) * fwd, axis=1)
        track.dof[:, constants.DOF_INDEX[f"{name}_shoulder_y"]] = 0.9 * ahead
    track.dof[:, constants.DOF_INDEX["abdomen_y"]] = 0.05 * speed
    return track


def rest_arms(dof: np.ndarray, elbow: float = -0.35, spread: float = 0.08) -> None:
    """Writes a relaxed arms-down pose (slightly bent elbows, arms a little away from the body) into `dof`."""
    dof[:, constants.DOF_INDEX["right_shoulder_x"]] = -spread
    dof[:, constants.DOF_INDEX["left_shoulder_x"]] = spread
    dof[:, constants.DOF_INDEX["right_elbow"]] = elbow
    dof[:, constants.DOF_INDEX["left_elbow"]] = elbow


def path(
    fps: float, duration: float, speed: float, turn_rate: float, yaw0: float = 0.0, ramp: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Returns a pelvis ground path [T, 2] and heading [T] that accelerates to `speed` (m/s) over `ramp` s,
    turns at `turn_rate` (rad/s, scaled with speed) and decelerates to a stop at `duration`."""
    t = np.arange(round(duration * fps) + 1) / fps
    v = speed * smoothstep(t / ramp) * smoothstep((duration - t) / ramp)
    w = turn_rate * v / max(speed, 1e-6)
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / fps)])
    vel = v[:, None] * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    xy = np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) / fps, axis=0)])
    return xy, yaw

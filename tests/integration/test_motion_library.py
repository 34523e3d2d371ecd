"""MotionLibrary sampling: RSI states and discriminator demos through the env's feature function."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physhsi import features
from physhsi import geometry as geo
from physhsi.config import Config
from physhsi.errors import DataError
from physhsi.humanoid import constants, kinematics
from physhsi.motion.clip import MotionClip, ObjectTrack, save_clip
from physhsi.motion.library import MotionLibrary, read_dataset, resample
from physhsi.motion.synth import sit, walk


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("lib")
    save_clip(walk(1.0, 0.5)[0], d / "walk.npz")
    save_clip(sit(0.42)[0], d / "sit.npz")
    (d / "dataset.yaml").write_text("- {file: walk.npz, weight: 1}\n- {file: sit.npz, weight: 3}\n")
    return d / "dataset.yaml"


def test_demo_observation_equals_env_features(dataset: Path) -> None:
    lib = MotionLibrary(read_dataset(dataset), control_hz=30, history=2)
    obs = lib.sample_demo_observations(256, np.random.default_rng(1))
    assert obs.shape == (256, 2 * features.STATE_DIM) and obs.dtype == np.float32
    # recompute one sit window directly with state_features and compare
    clip = lib.clip(1)
    r = resample(clip, 30)
    lin, ang = (
        kinematics.root_linear_velocity(r["root_pos"], 30),
        kinematics.root_angular_velocity(r["root_quat"], 30),
    )
    vel = kinematics.dof_velocities(r["dof_pos"], 30)
    body, _ = kinematics.forward_kinematics(r["root_pos"], r["root_quat"], r["dof_pos"])
    ref = features.state_features(r["root_pos"], r["root_quat"], lin, ang, r["dof_pos"], vel,
                           body[:, list(constants.KEY_BODY_IDS)], r["obj_pos"], r["obj_quat"])  # fmt: skip
    pairs = np.concatenate([ref[:-1], ref[1:]], axis=1)
    sit_rows = obs[np.abs(obs[:, features.OBJ_POS.start]) < 9.0]
    dist = np.min(np.abs(sit_rows[:, None, :] - pairs[None]).max(-1), axis=1)
    assert np.sum(dist < 1e-5) > 20  # many sampled rows are exactly sit windows


def test_locomotion_demos_get_random_objects(dataset: Path) -> None:
    lib = MotionLibrary(read_dataset(dataset), history=3)
    obs = lib.sample_demo_observations(2000, np.random.default_rng(2)).reshape(2000, 3, features.STATE_DIM)
    planar = np.linalg.norm(obs[:, -1, features.OBJ_POS.start : features.OBJ_POS.start + 2], axis=-1)
    rot = obs[:, -1, features.OBJ_ROT]
    np.testing.assert_allclose(np.linalg.norm(rot[:, :3], axis=-1), 1.0, atol=1e-5)
    far = planar > 1.5  # sit clips keep their chair within ~3.3 m; walks get objects 1-10 m away
    assert far.sum() > 100 and planar.max() <= 10.0 + 1e-4 and planar.max() > 7.0
    # a static object: its distance from the root changes only by the root motion over the H frames
    # (the root rotation is heading-local, so the world heading cannot be read back from the state)
    dist = [
        np.linalg.norm(obs[:, k, features.OBJ_POS.start : features.OBJ_POS.start + 2], axis=-1)
        for k in range(3)
    ]
    step = np.abs(dist[2] - dist[0])
    assert np.median(step) < 0.2  # relative position changes only by the root motion (<0.1 m / 2 steps)


def test_weights_and_lengths_drive_clip_choice(dataset: Path) -> None:
    lib = MotionLibrary(read_dataset(dataset))
    states = lib.sample_reference_states(6000, np.random.default_rng(3))
    lengths = np.array([e.duration for e in lib.entries])
    expected = np.array([1.0, 3.0]) * lengths / np.dot([1.0, 3.0], lengths)
    frac = np.bincount(states.clip, minlength=2) / 6000
    np.testing.assert_allclose(frac, expected, atol=0.03)
    assert np.all(states.has_object == (states.clip == 1))


def test_reference_states_are_consistent_clip_states(dataset: Path) -> None:
    lib = MotionLibrary(read_dataset(dataset))
    s = lib.sample_reference_states(64, np.random.default_rng(4))
    assert s.root_pos.shape == (64, 3) and s.dof_vel.shape == (64, constants.NUM_DOFS)
    np.testing.assert_allclose(np.linalg.norm(s.root_quat, axis=1), 1.0, atol=1e-9)
    for i in range(0, 64, 9):
        clip = lib.clip(int(s.clip[i]))
        k = round(s.time[i] * clip.fps)
        np.testing.assert_allclose(s.root_pos[i], clip.root_pos[k], atol=1e-9)
        np.testing.assert_allclose(s.dof_pos[i], clip.dof_pos[k], atol=1e-9)
    free = ~s.has_object
    dist = np.linalg.norm(s.obj_pos[free, :2] - s.root_pos[free, :2], axis=1)
    assert np.all((dist >= 1.0 - 1e-9) & (dist <= 10.0 + 1e-9))


def test_resample_interpolates_to_control_rate() -> None:
    t = np.arange(61) / 60.0
    root = np.column_stack([t, np.zeros(61), np.full(61, 0.9)])
    quat = geo.yaw_quat(t)
    obj = ObjectTrack("box", np.ones(3) * 0.3, root + 1.0, quat)
    clip = MotionClip("lin", 60.0, root, quat, np.tile(t[:, None], (1, 28)), obj=obj)
    r = resample(clip, 25.0)
    assert r["root_pos"].shape == (26, 3)
    np.testing.assert_allclose(r["root_pos"][:, 0], np.arange(26) / 25.0, atol=1e-12)
    np.testing.assert_allclose(geo.heading_angle(r["root_quat"]), np.arange(26) / 25.0, atol=1e-9)
    np.testing.assert_allclose(r["obj_pos"][:, 0], np.arange(26) / 25.0 + 1.0, atol=1e-12)


def test_from_config_builds_the_builtin_set(tmp_path: Path) -> None:
    from dataclasses import replace

    cfg = Config()
    cfg = replace(cfg, motion=replace(cfg.motion, cache_dir=str(tmp_path)))
    lib = MotionLibrary.from_config(cfg)
    assert len(lib) >= 10 and lib.history == cfg.env.amp_history
    obs = lib.sample_demo_observations(32, np.random.default_rng(0))
    assert obs.shape == (32, cfg.env.amp_history * features.STATE_DIM) and np.isfinite(obs).all()


BUILTIN_WALK = Path(__file__).parents[2] / "physhsi/data/motions/walk_amp_humanoid_walk.npz"


@pytest.mark.parametrize("goal", ["ahead", "random"])
def test_locomotion_objects_are_placed_ahead_of_the_walk(goal: str) -> None:
    lib = MotionLibrary([(BUILTIN_WALK, 1.0)], history=2, locomotion_goal=goal)
    fr = lib.frames()
    s = lib.sample_reference_states(600, np.random.default_rng(5))
    g = s.frame
    np.testing.assert_array_equal(g, fr["start"][s.clip] + np.round(s.time * lib.control_hz).astype(int))
    to_obj = s.obj_pos[:, :2] - s.root_pos[:, :2]
    travel = fr["travel"][g]
    assert np.all(np.linalg.norm(travel, axis=1) > 0.99)  # the real walk clip travels everywhere
    cos = np.sum(to_obj * travel, axis=1) / np.linalg.norm(to_obj, axis=1)
    if goal == "ahead":  # within the +-20 degree spread of where the clip walks to
        assert np.all(cos > np.cos(np.deg2rad(20.0)) - 1e-6)
    else:  # uniform bearings: about half behind
        assert 0.35 < np.mean(cos < 0.0) < 0.65
    # the direction is the clip's own: the root really is further along it 2 s later
    later = np.minimum(g + 60, fr["start"][s.clip] + fr["length"][s.clip] - 1)
    moved = np.sum((fr["root_pos"][later, :2] - fr["root_pos"][g, :2]) * travel, axis=1)
    assert np.median(moved) > 0.5


def test_unknown_locomotion_goal_is_an_error() -> None:
    with pytest.raises(DataError, match="locomotion_goal"):
        MotionLibrary([(BUILTIN_WALK, 1.0)], locomotion_goal="behind")


def test_mirror_adds_the_reflection_of_every_clip(dataset: Path) -> None:
    plain = MotionLibrary(read_dataset(dataset))
    both = MotionLibrary(read_dataset(dataset), mirror=True)
    assert len(both) == 2 * len(plain)
    assert [e.name for e in both.entries[len(plain) :]] == [e.name + "_mirrored" for e in plain.entries]
    fr, fm = plain.frames(), both.frames()
    n = len(fr["root_pos"])
    np.testing.assert_allclose(fm["root_pos"][n:, 1], -fr["root_pos"][:, 1])
    np.testing.assert_allclose(
        fm["features"][n:, features.ROOT_HEIGHT], fr["features"][:, features.ROOT_HEIGHT]
    )

"""In-place object scaling equals compiling the scaled object; perturbations really push things."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from physhsi.config import Config
from physhsi.envs import make_env, scene_model
from physhsi.envs.object_rescale import ObjectScaler
from physhsi.envs.perturb import PerturbConfig
from physhsi.humanoid import constants, mjcf
from physhsi.scene import families


def _compiled_at(obj, scale: float, free: bool) -> mujoco.MjModel:
    body = obj.mjcf_body(scene_model.OBJECT_BODY, pos=(3.0, 0.0, 0.0), scale=scale, free=free)
    return mjcf.compile_model(mjcf.scene_xml(body, asset_xml=obj.mjcf_assets(scene_model.OBJECT_BODY, scale)))


@pytest.mark.parametrize(("family", "free", "scale"), [("chair", False, 1.17), ("box", True, 0.6)])
def test_in_place_scaling_matches_compiled_model(family: str, free: bool, scale: float) -> None:
    obj = families.make_instance(family, 0, "train", 1)
    tpl = scene_model.build_template(obj, free_object=free)
    model = tpl.private_model()
    ObjectScaler(model, tpl.layout.object_body).apply(scale)
    ref = _compiled_at(obj, scale, free)
    ob = tpl.layout.object_body
    geoms = np.flatnonzero(model.geom_bodyid == ob)
    for name in ("geom_size", "geom_pos", "geom_aabb", "geom_rbound"):
        np.testing.assert_allclose(
            getattr(model, name)[geoms], getattr(ref, name)[geoms], atol=2e-5, err_msg=name
        )
    np.testing.assert_allclose(model.body_mass[ob], ref.body_mass[ob], rtol=1e-4)
    np.testing.assert_allclose(model.body_inertia[ob], ref.body_inertia[ob], rtol=1e-3)
    nodes = slice(model.body_bvhadr[ob], model.body_bvhadr[ob] + model.body_bvhnum[ob])
    np.testing.assert_allclose(model.bvh_aabb[nodes], ref.bvh_aabb[nodes], atol=2e-5)
    # same physics: drop the humanoid onto/next to the object in both models
    d1, d2 = mujoco.MjData(model), mujoco.MjData(ref)
    for m, d in ((model, d1), (ref, d2)):
        mujoco.mj_setConst(m, d)
        d.qpos[0:3] = [3.0, 0.0, 1.4]
        d.ctrl[:] = 0.0
        mujoco.mj_step(m, d, nstep=60)
    assert d1.ncon > 0
    np.testing.assert_allclose(d1.qpos, d2.qpos, atol=1e-4)


def test_rescaling_twice_is_absolute() -> None:
    tpl = scene_model.build_template(families.make_instance("sofa", 0, "train", 0), free_object=False)
    model = tpl.private_model()
    sc = ObjectScaler(model, tpl.layout.object_body)
    before = model.geom_size.copy()
    sc.apply(1.2)
    sc.apply(0.8)
    sc.apply(1.0)
    np.testing.assert_allclose(model.geom_size, before)
    np.testing.assert_array_equal(tpl.model.geom_size, before)  # the shared template is untouched


def test_projectiles_hit_the_character() -> None:
    perturb = PerturbConfig(num_projectiles=20, throw_speed=8.0)
    env = make_env("sit", Config(), perturb=perturb)
    env.reset(seed=4)
    core = env.core
    core.schedule.launch_steps[:] = np.arange(2, 22)  # launch one ball per step from step 2
    balls = core.scene.template.layout.projectile_bodies
    touched = set()
    for _ in range(40):
        env.step(constants.standing_action())
        d, m = core.data, core.model
        for c in d.contact[: d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 in balls and 1 <= b2 <= 15) or (b2 in balls and 1 <= b1 <= 15):
                touched.add(int(b1 if b1 in balls else b2))
    assert len(touched) >= 10  # most of the 20 balls reach the character
    assert core.schedule.next_launch == 20


def test_object_moves_mid_episode() -> None:
    env = make_env("sit", Config(), perturb=PerturbConfig(move_object_prob=1.0))
    env.reset(seed=2)
    core = env.core
    step = core.schedule.move_step
    assert 0 < step < core.max_steps
    body = core.scene.template.layout.object_body
    before = core.data.xpos[body].copy()
    for _ in range(step):
        env.step(constants.standing_action())
    moved = np.linalg.norm(core.data.xpos[body][:2] - before[:2])
    assert 0.5 <= moved <= 2.0 + 1e-6
    assert np.allclose(core.targets_world[0][:2], core.data.xpos[body][:2], atol=0.3)  # target moved along

"""Perturbations for robustness tests: projectiles thrown at the character and moving the object mid-episode.

Projectiles are free spheres compiled into the scene (only when requested) and parked far away with
collisions off and gravity compensated, so they cost almost nothing until launched. A launch switches
collisions and gravity back on in the env's private model and throws the ball from `throw_distance` m
away on a ballistic arc that passes through the pelvis at `throw_speed` m/s (horizontal).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from physhsi.envs.scene_model import SceneLayout
from physhsi.errors import ConfigError


@dataclass(frozen=True)
class PerturbConfig:
    """Perturbation settings; the defaults disable everything."""

    num_projectiles: int = 0  # balls thrown per episode at uniform random times
    projectile_mass: float = 1.2  # kg
    throw_speed: float = 6.0  # m/s, horizontal speed of a ball
    throw_distance: float = 2.5  # m, horizontal launch distance from the pelvis
    move_object_prob: float = 0.0  # chance per episode that the object is teleported once
    move_object_distance: tuple[float, float] = (0.5, 2.0)  # m, how far it moves

    def __post_init__(self) -> None:
        if self.num_projectiles < 0 or self.projectile_mass <= 0 or self.throw_speed <= 0:
            raise ConfigError("perturb: num_projectiles >= 0, projectile_mass > 0, throw_speed > 0 required")
        if not 0.0 <= self.move_object_prob <= 1.0:
            raise ConfigError(f"perturb.move_object_prob: must be in [0, 1], got {self.move_object_prob}")


@dataclass
class PerturbSchedule:
    """When things happen in one episode (control steps)."""

    launch_steps: np.ndarray  # [K] sorted
    move_step: int  # -1 = never
    next_launch: int = 0


def draw_schedule(cfg: PerturbConfig, max_steps: int, rng: np.random.Generator) -> PerturbSchedule:
    """Returns the random launch steps (after the first second) and object-move step of one episode."""
    lo = min(30, max_steps - 1)
    launches = np.sort(rng.integers(lo, max_steps, size=cfg.num_projectiles))
    move = int(rng.integers(max_steps // 5, max(max_steps * 4 // 5, max_steps // 5 + 1)))
    return PerturbSchedule(launches, move if rng.random() < cfg.move_object_prob else -1)


def park_projectiles(model: mujoco.MjModel, data: mujoco.MjData, layout: SceneLayout) -> None:
    """Puts every projectile back in its parking spot: no collision, gravity compensated, at rest."""
    for k, (body, qadr, dadr, geom) in enumerate(
        zip(
            layout.projectile_bodies,
            layout.projectile_qpos,
            layout.projectile_dof,
            layout.projectile_geoms,
            strict=True,
        )
    ):
        model.geom_contype[geom] = 0
        model.geom_conaffinity[geom] = 0
        model.body_gravcomp[body] = 1.0
        data.qpos[qadr : qadr + 7] = [200.0 + k, 0.0, 5.0, 1.0, 0.0, 0.0, 0.0]
        data.qvel[dadr : dadr + 6] = 0.0


def launch_projectile(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    layout: SceneLayout,
    k: int,
    cfg: PerturbConfig,
    rng: np.random.Generator,
) -> None:
    """Throws projectile `k` at the pelvis (body 1) from a random horizontal direction."""
    body, qadr, dadr, geom = (
        layout.projectile_bodies[k],
        layout.projectile_qpos[k],
        layout.projectile_dof[k],
        layout.projectile_geoms[k],
    )
    model.geom_contype[geom] = 1
    model.geom_conaffinity[geom] = 1
    model.body_gravcomp[body] = 0.0
    aim = data.xpos[1].copy()
    ang = rng.uniform(0.0, 2.0 * np.pi)
    start = aim + np.array([cfg.throw_distance * np.cos(ang), cfg.throw_distance * np.sin(ang), 0.0])
    start[2] = rng.uniform(1.0, 1.6)
    flight = cfg.throw_distance / cfg.throw_speed
    g = model.opt.gravity
    # p(t) = start + v t + g t^2 / 2 hits `aim` at t = flight.
    vel = (aim - start) / flight - 0.5 * g * flight
    data.qpos[qadr : qadr + 7] = [*start, 1.0, 0.0, 0.0, 0.0]
    data.qvel[dadr : dadr + 6] = [*vel, 0.0, 0.0, 0.0]

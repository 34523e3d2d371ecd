"""Builds the learner core for the service (dims, the real Learner + checkpoints, or the transport sink)
and the unstarted service around it.

The env package owns the observation layout and the AMP demo source: the service asks it through
`physhsi.envs.observation_dims` (unless `physhsi learner --obs-dim/--amp-dim` give both sizes) and
`physhsi.envs.demo_sampler`, imported where a core needs them (the package loads MuJoCo and the scenes).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from learner.service.sink_learner import SinkCore
from learner.service.synthetic import mlp_arrays
from learner.service.trainer_loop import Checkpointer
from learner.service.version_mark import version_after_restart
from physhsi.interfaces import Core

if TYPE_CHECKING:
    from learner.learner import Learner
    from learner.service.server import LearnerService
from physhsi.config import Config
from physhsi.humanoid.constants import NUM_DOFS

log = logging.getLogger(__name__)


def resolve_dims(cfg: Config, obs_dim: int | None = None, amp_dim: int | None = None) -> tuple[int, int]:
    """Returns (obs_dim, amp_dim): the CLI values where given (> 0), else `physhsi.envs.observation_dims(cfg)`."""
    obs, amp = obs_dim or 0, amp_dim or 0
    if obs > 0 and amp > 0:
        return obs, amp
    from physhsi.envs import observation_dims

    env_obs, env_amp = observation_dims(cfg)
    return obs or int(env_obs), amp or int(env_amp)


def sink_core(cfg: Config, obs_dim: int, seed: int = 0) -> SinkCore:
    """Returns a SinkCore serving a policy-shaped MLP (cfg.ppo.policy_hidden) that never trains."""
    arrays = mlp_arrays(np.random.default_rng(seed), obs_dim, cfg.ppo.policy_hidden, NUM_DOFS)
    return SinkCore(arrays, cfg.ppo.batch_samples)


def checkpointer_for(learner: Learner, run_dir: str | Path, keep: int) -> Checkpointer:
    """Returns a checkpointer writing `learner` to `run_dir/checkpoints/ckpt_<version>.pt` and keeping the
    newest `keep`."""
    from learner.checkpoint import save_checkpoint
    from physhsi.run.checkpoint_file import checkpoint_path, prune_checkpoints

    def write() -> str:
        path = save_checkpoint(learner, checkpoint_path(run_dir, learner.version))
        prune_checkpoints(run_dir, keep)
        return str(path)

    return write


def warm_start(cfg: Config, core: Learner) -> None:
    """Fits a fresh learner's policy mean to PD-tracked mocap (`ppo.bc_starts`, learner/bc.py)."""
    from learner.bc import fit_policy_mean
    from physhsi.envs.imitation_data import tracking_pairs

    t0 = time.monotonic()
    obs, actions = tracking_pairs(cfg, cfg.ppo.bc_starts, seed=cfg.env.seed)
    losses = fit_policy_mean(core.nets.policy, obs, actions, epochs=cfg.ppo.bc_epochs, seed=cfg.env.seed)
    log.info(
        "behaviour-cloning warm start: %d pairs from %d tracked starts, mse %.4f -> %.4f, %.0f s",
        len(obs), cfg.ppo.bc_starts, losses[0], losses[-1], time.monotonic() - t0,
    )  # fmt: skip


def learner_core(cfg: Config, obs_dim: int, amp_dim: int, resume: bool) -> tuple[Learner, Checkpointer]:
    """Returns (Learner, checkpointer); with `resume` the newest checkpoint in cfg.learner.run_dir is loaded."""
    from learner.checkpoint import load_newest_learner
    from learner.learner import Learner
    from physhsi.envs import demo_sampler
    from physhsi.run.checkpoint_file import remove_orphan_temps

    sampler = demo_sampler(cfg)
    run_dir = cfg.learner.run_dir
    remove_orphan_temps(run_dir)  # a crash mid-write leaves one; nothing else ever deletes it
    loaded = load_newest_learner(run_dir, sampler, cfg.learner.device, cfg) if resume else None
    core = loaded[0] if loaded is not None else Learner(cfg, obs_dim, amp_dim, sampler, cfg.learner.device)
    if loaded is None and cfg.ppo.bc_starts > 0:
        warm_start(cfg, core)
    if resume:  # continue above every version published before the restart, checkpoint or not
        core.version = version_after_restart(core.version, run_dir)
    return core, checkpointer_for(core, run_dir, cfg.learner.keep_checkpoints)


def build_service(
    cfg: Config,
    resume: bool = False,
    core: str = "learner",
    obs_dim: int | None = None,
    amp_dim: int | None = None,
) -> LearnerService:
    """Returns an unstarted LearnerService for `cfg` with the real Learner (or the transport-only sink).

    The bind/token check runs first, before building a (possibly large) core.
    """
    from learner.service.server import LearnerService, ServiceOptions
    from transport.auth import check_bind

    check_bind(cfg.service.bind, cfg.service.token)
    obs, amp = resolve_dims(cfg, obs_dim, amp_dim)
    checkpointer = None
    the_core: Core
    if core == "sink":
        sink = sink_core(cfg, obs)
        the_core = sink
        if resume:  # the sink has no checkpoints; its versions still must not go backwards
            sink.version = version_after_restart(sink.version, cfg.learner.run_dir)
    else:
        the_core, checkpointer = learner_core(cfg, obs, amp, resume)
    return LearnerService(the_core, ServiceOptions.from_config(cfg, obs, amp), checkpointer)

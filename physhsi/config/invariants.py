"""Value invariants of a resolved Config: one table of per-key rules plus a few cross-key rules.

Types are checked by the loader while building; these rules catch values that are typed right but
meaningless (a negative batch, a NaN learning rate, zero server threads). Each failure is one line naming
the key, the value and the requirement, e.g. `ppo.batch_samples = -128: must be an integer >= 1`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from physhsi.config.schema import Config
from physhsi.errors import ConfigError

Rule = tuple[str, Callable[[Any], bool], str]  # (key path, predicate, requirement text)


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def at_least(low: float) -> tuple[Callable[[Any], bool], str]:
    """Returns (predicate, requirement) for a finite number >= `low`."""
    return (lambda v: _finite(v) and v >= low), f"must be a finite number >= {low:g}"


def above(low: float) -> tuple[Callable[[Any], bool], str]:
    """Returns (predicate, requirement) for a finite number > `low`."""
    return (lambda v: _finite(v) and v > low), f"must be a finite number > {low:g}"


def within(low: float, high: float) -> tuple[Callable[[Any], bool], str]:
    """Returns (predicate, requirement) for a number in the closed interval [low, high]."""
    return (lambda v: _finite(v) and low <= v <= high), f"must be in [{low:g}, {high:g}]"


def _finite_any() -> tuple[Callable[[Any], bool], str]:
    return _finite, "must be a finite number"


def _port() -> tuple[Callable[[Any], bool], str]:
    return (lambda v: 0 <= v < 65536), "must be a port number (0-65535; 0 = any free port)"


def _rules(spec: dict[str, tuple[Callable[[Any], bool], str]]) -> tuple[Rule, ...]:
    return tuple((key, pred, text) for key, (pred, text) in spec.items())


RULES: tuple[Rule, ...] = _rules(
    {
        "env.sim_hz": at_least(1),
        "env.control_hz": at_least(1),
        "env.amp_history": at_least(2),
        "env.rsi_prob": within(0, 1),
        "env.scene_pool_size": at_least(1),
        "env.termination_height": _finite_any(),
        "env.box_termination_height": _finite_any(),
        "task.episode_seconds": at_least(0),
        "task.target_speed": above(0),
        "task.progress_weight": at_least(0),
        "task.tracking_weight": at_least(0),
        "task.success_threshold": above(0),
        "ppo.action_log_std": _finite_any(),
        "ppo.action_log_std_final": _finite_any(),
        "ppo.action_std_warmup_samples": at_least(0),
        "ppo.bc_starts": at_least(0),
        "env.physics_threads": at_least(1),
        "ppo.bc_epochs": at_least(1),
        "ppo.learning_rate": above(0),
        "ppo.kl_target": at_least(0),
        "ppo.min_learning_rate": above(0),
        "ppo.max_learning_rate": above(0),
        "ppo.is_clip": above(0),
        "ppo.gamma": (lambda v: _finite(v) and 0 < v <= 1, "must be in (0, 1]"),
        "ppo.gae_lambda": within(0, 1),
        "ppo.clip_ratio": above(0),
        "ppo.horizon": at_least(1),
        "ppo.minibatch_size": at_least(1),
        "ppo.epochs": at_least(1),
        "ppo.critic_coef": at_least(0),
        "ppo.bounds_loss_coef": at_least(0),
        "ppo.grad_norm": above(0),
        "ppo.batch_samples": at_least(1),
        "ppo.max_policy_lag": at_least(0),
        "amp.task_reward_weight": at_least(0),
        "amp.style_reward_weight": at_least(0),
        "amp.disc_reward_scale": at_least(0),
        "amp.alive_bonus": _finite_any(),
        "amp.disc_coef": at_least(0),
        "amp.disc_logit_reg": at_least(0),
        "amp.disc_grad_penalty": at_least(0),
        "amp.disc_weight_decay": at_least(0),
        "amp.demo_batch_size": at_least(1),
        "amp.demo_buffer_size": at_least(1),
        "amp.disc_minibatch_size": at_least(1),
        "amp.replay_size": at_least(1),
        "amp.replay_keep_prob": within(0, 1),
        "actors.num_actors": at_least(0),
        "actors.max_actors": at_least(1),
        "actors.envs_per_actor": at_least(1),
        "actors.max_unacked_fragments": at_least(1),
        "actors.torch_threads": at_least(1),
        "actors.max_restarts": at_least(-1),  # Ray: -1 = restart forever
        "actors.heartbeat_seconds": above(0),
        "actors.stale_after_seconds": above(0),
        "actors.expire_after_seconds": at_least(0),
        "scene.train_instances": at_least(0),
        "scene.test_sit_instances": at_least(0),
        "scene.test_lie_instances": at_least(0),
        "learner.checkpoint_every_updates": at_least(0),
        "learner.keep_checkpoints": at_least(1),
        "learner.torch_threads": at_least(0),
        "service.grpc_port": _port(),
        "service.status_port": _port(),
        "service.max_message_bytes": at_least(1024),
        "service.max_fragments_per_second_per_actor": at_least(0),  # 0 = no rate limit
        "service.grpc_workers": at_least(1),
        "service.ingest_queue_fragments": at_least(1),
        "service.max_abs_obs": above(0),
        "service.max_abs_amp_obs": above(0),
        "service.max_abs_action": above(0),
        "service.max_abs_logp": above(0),
        "service.max_abs_reward": above(0),
        "service.max_abs_episode_return": above(0),
        "service.seq_window": at_least(1),
        "service.max_registered_actors": at_least(1),
        "service.status_max_connections": at_least(1),
    }
)


def _get(cfg: Config, key: str) -> Any:
    obj: Any = cfg
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def _cross_rules(cfg: Config) -> list[tuple[bool, str]]:
    """Returns (ok, message) for rules that relate several keys."""
    env, ppo, actors = cfg.env, cfg.ppo, cfg.actors
    return [
        (env.sim_hz % env.control_hz == 0, "env.sim_hz must be a multiple of env.control_hz"),
        (
            0 < env.min_object_distance <= env.max_object_distance,
            "env.min_object_distance must be > 0 and <= env.max_object_distance",
        ),
        (
            ppo.min_learning_rate <= ppo.max_learning_rate,
            f"ppo.min_learning_rate = {ppo.min_learning_rate:g} must be <= "
            f"ppo.max_learning_rate = {ppo.max_learning_rate:g}",
        ),
        (
            actors.num_actors <= actors.max_actors,
            f"actors.num_actors = {actors.num_actors} must be <= actors.max_actors = {actors.max_actors}",
        ),
        (cfg.learner.device in ("cpu", "cuda"), "learner.device must be 'cpu' or 'cuda'"),
        (
            cfg.task.name.startswith("carry") or cfg.scene.train_instances >= 1,
            f"scene.train_instances = {cfg.scene.train_instances} must be >= 1 for task {cfg.task.name!r}",
        ),
        (
            all(math.isfinite(v) and v > 0 for v in cfg.scene.box_size),
            f"scene.box_size = {list(cfg.scene.box_size)}: need three positive extents in metres",
        ),
        (
            cfg.motion.locomotion_goal in ("ahead", "random"),
            f"motion.locomotion_goal = {cfg.motion.locomotion_goal!r} must be 'ahead' or 'random'",
        ),
    ]


def violations(cfg: Config) -> list[str]:
    """Returns one message per broken invariant, per-key rules first (empty list when `cfg` is valid)."""
    out = []
    for key, ok, requirement in RULES:
        value = _get(cfg, key)
        if not ok(value):
            out.append(f"{key} = {value!r}: {requirement}")
    if out:  # cross-key rules may not even be computable (e.g. control_hz = 0)
        return out
    return [message for ok, message in _cross_rules(cfg) if not ok]


def require(cfg: Config, *keys: str) -> None:
    """Raises ConfigError for the first of `keys` whose per-key rule `cfg` breaks (returns None when all hold).

    For code that takes a Config built in Python (`Config()` + `dataclasses.replace`), which never passed
    through the loader: it checks the same table, so a rule is still written once.
    """
    for key, ok, requirement in RULES:
        if key in keys and not ok(_get(cfg, key)):
            raise ConfigError(f"{key} = {_get(cfg, key)!r}: {requirement}")
